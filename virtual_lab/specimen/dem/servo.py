"""Quasi-static stress control of a periodic DEM cell (a servo on the cell's three normal strains).

The servo drives the cell to a target stress (σ_xx, σ_yy, σ_zz) [Pa] by alternating

1. a **move**: the cell strains change affinely by Δε at a bounded strain rate (the inertial
   number I = ε̇ d √(ρ/p) stays below ``inertial_number``), and
2. a **relaxation**: the cell held, the particles settle under Cundall's damping until the
   unbalanced-force ratio falls below ``force_tol`` (or ``max_relax_steps`` pass);

with Δε from a quasi-Newton step on the measured stress error, Δε = J⁻¹ (σ_target − σ), J the
cell's tangent stiffness dσ/dε estimated by Broyden's update from the moves already made (YADE's
``PeriTriaxController`` servos the strain *rate* on the stress error; the quasi-Newton form
takes the same information and converges in a few moves on a near-linear response).

**Path** (``ServoSettings.path``; ``auto``: the model's choice, :attr:`Servo.auto_path`).  The
tangential law is incremental, so the state reached depends on the strain path, not on the end
strain alone.  With ``straight`` (auto for the lattices) every trial strain is reached from the
point's start state, read back exactly from a LAMMPS restart file, by one straight move: the
point's result is that of the straight strain path from the committed state to the converged
strain — the path the array models assume — whatever the iterations were.  With
``incremental`` each correction moves on from the last trial; the detours stay in the history.
With ``continuous`` (auto for random packings) the cell is under stress control throughout
(:meth:`Servo._solve_continuous`): a packing that creeps at a held strain is followed.

**Convergence criterion** (stated per point in :class:`ServoReport`): the point is converged when
the unbalanced-force ratio is at most ``force_tol`` **and** the largest stress error
max_i |σ_i − σ_target,i| is at most ``stress_tol`` · max_i |σ_target,i|.  A point that does not
meet both within ``max_moves`` moves, or whose last ``stall_moves`` trials did not halve the
best error (past the packing's strength every trial ends on the same stress plateau) — on the
continuous path: within ``max_steps``, or whose cell strained by more than ``flow_strain`` on
the way (the packing flows) — is not converged: the model reports it as failed, with an Event,
and does not commit it.

The servo knows the engine only through ``measure()``, ``move(dstrain, steps, damped)``,
``run(steps)``, ``strain()``, ``save_state(name)`` / ``load_state(path)`` (the straight path and
:meth:`Servo.probe`), ``steps``, ``dt`` and ``mean_radius`` / ``density``, so it is tested on a
stand-in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError

PATHS = ("auto", "straight", "incremental", "continuous")

def contact_strain(pressure: float, radius: float, modulus: float, poisson: float, coordination: float,
                   solid_fraction: float) -> float:
    """Contact strain overlap/diameter expected at mean stress ``pressure`` [Pa]: the mean contact
    force N = π d² p / (Z φ) of an isotropic packing (Love–Weber; N = 4 p r² for loose-3d, Z = 6,
    φ = π/6) and Hertz α = (3N / 4E*√R*)^{2/3}, R* = r/2.  ``coordination`` Z below 3 (a gas)
    counts as 6."""
    Z = coordination if coordination >= 3 else 6.0
    d = 2.0 * radius
    N = math.pi * d**2 * max(pressure, 1.0) / (Z * solid_fraction)
    estar = modulus / (2.0 * (1.0 - poisson**2))
    alpha = (3.0 * N / (4.0 * estar * math.sqrt(0.5 * radius))) ** (2.0 / 3.0)
    return alpha / d


@dataclass
class ServoSettings:
    """Knobs of the servo (see the module docstring).  Stresses relative, strains absolute."""

    stress_tol: float = 1e-4
    force_tol: float = 1e-4
    max_moves: int = 40
    #: give up when this many trials in a row did not halve the best stress error
    stall_moves: int = 6
    max_relax_steps: int = 20_000
    relax_chunk: int = 100
    inertial_number: float = 1e-3
    min_move_steps: int = 20
    #: largest strain of one move, relative to the current contact strain (Hertzian guard)
    max_relative_step: float = 0.5
    #: strain of each probe move of :meth:`Servo.probe`, relative to the contact strain
    probe_strain: float = 0.02
    #: ``straight``: every trial strain is reached by one straight move from the point's start
    #: state (read back from a restart file); ``incremental``: each correction moves on from
    #: the last trial (cheaper, but its detours stay in the tangential history)
    path: str = "auto"
    #: continuous path: strain step per chunk = gain · J⁻¹ (σ_target − σ)
    gain: float = 0.5
    #: continuous path: a point given up after this many steps, or when the cell strains by more
    #: than flow_strain on the way to it (the packing flows: past its strength)
    max_steps: int = 200_000
    flow_strain: float = 0.02
    #: relative error allowed on a move's tangential increments (sets its steps, _move_steps)
    path_accuracy: float = 1e-5

    def __post_init__(self):
        if self.path not in PATHS:
            raise InputError("path", self.path, "one of " + ", ".join(PATHS))
        for name in ("stress_tol", "force_tol", "inertial_number", "max_relative_step", "probe_strain",
                     "path_accuracy", "gain", "flow_strain"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(name, value, "a number > 0")
        for name in ("max_moves", "stall_moves", "max_relax_steps", "relax_chunk", "min_move_steps", "max_steps"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise InputError(name, value, "an integer >= 1")

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass
class ServoReport:
    """How one stress point was reached: ``converged``, ``moves``, ``steps`` (time steps),
    ``stress_error`` (relative, as in the criterion), ``unbalanced`` (ratio), the target and the
    stress reached [Pa], ``strain`` (3,) of the cell, ``sliding`` fraction of contacts."""

    converged: bool
    moves: int
    steps: int
    stress_error: float
    unbalanced: float
    target: list
    stress: list
    strain: list
    sliding: float = 0.0
    contacts: int = 0
    reason: str = ""
    #: relative stress error after each trial (the first entry: before any move)
    errors: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class Servo:
    engine: object
    settings: ServoSettings = field(default_factory=ServoSettings)
    #: tangent stiffness estimate dσ/dε (3, 3) [Pa], carried from point to point
    jacobian: np.ndarray | None = None
    #: whether :attr:`jacobian` comes from :meth:`probe` (and Broyden's updates since)
    probed: bool = False
    #: the path of ``ServoSettings.path = "auto"`` (the model sets it: straight for the regular
    #: lattices, continuous for random packings)
    auto_path: str = "straight"

    @property
    def path(self) -> str:
        return self.auto_path if self.settings.path == "auto" else self.settings.path

    # ------------------------------------------------------------------ pieces
    def _error(self, stress, target):
        scale = max(float(np.max(np.abs(target))), 1e-300)
        return float(np.max(np.abs(stress - target))) / scale

    def _move_steps(self, dstrain, pressure, contact_strain) -> int:
        """Time steps for a move of ``dstrain``: the most of

        * the strain rate bounded by the inertial number I = ε̇ d √(ρ / p) (GDR MiDi 2004:
          I < 1e-3 is quasi-static);
        * the accuracy of LAMMPS' explicit integration of the incremental tangential law: each
          step adds k_t(a) Δδ with the contact radius a at the step's end, so a move whose
          contact radii grow by Δa/a = Δα/2α ≈ |Δε| / 2ε_c over N steps overstates the
          tangential increment by (Δa/a) / 2N; N is chosen to keep that below
          ``path_accuracy`` (20 steps for 2 psi on the loose-3d lattice at 30 psi made its
          lateral strain 1.5 % too small; a dimer test shows the 1/N law);
        * ``min_move_steps``.
        """
        s = self.settings
        p = max(float(pressure), 1.0)
        d = 2.0 * self.engine.mean_radius
        rate = s.inertial_number / (d * math.sqrt(self.engine.density / p))
        big = float(np.max(np.abs(dstrain)))
        inertial = big / (rate * self.engine.dt)
        accuracy = big / (4.0 * max(contact_strain, 1e-12) * s.path_accuracy)
        return max(s.min_move_steps, int(math.ceil(max(inertial, accuracy))))

    def relax(self) -> tuple[dict, int]:
        """Run with the cell held until the unbalanced-force ratio is below ``force_tol``;
        returns (the last measurement, time steps run)."""
        s = self.settings
        run = 0
        state = self.engine.measure()
        while state["unbalanced"] > s.force_tol and run < s.max_relax_steps:
            self.engine.run(s.relax_chunk)
            run += s.relax_chunk
            state = self.engine.measure()
        return state, run

    def _initial_jacobian(self, pressure, contact_strain):
        """Isotropic Hertzian estimate: p ∝ ε^{3/2} gives the bulk tangent dp/dε_v = p/(2ε_c)
        (ε_c the isotropic contact strain); split into λ, μ with an effective Poisson's ratio of
        0.15, a value typical of granular assemblies (Broyden corrects it)."""
        K = max(pressure, 1.0) / (2.0 * max(contact_strain, 1e-12))
        nu = 0.15
        lam = 3.0 * K * nu / (1.0 + nu)
        mu = 1.5 * K * (1.0 - 2.0 * nu) / (1.0 + nu)
        return lam * np.ones((3, 3)) + 2.0 * mu * np.eye(3)

    def probe(self, contact_strain: float) -> np.ndarray:
        """Measure the tangent stiffness dσ/dε (3, 3) [Pa] by finite differences: from the
        relaxed state, one small move along each cell axis (``probe_strain`` · contact strain),
        relaxed and measured, each undone exactly by reading back a restart file of the state
        (the engine's ``save_state``/``load_state``).  The servo then starts a deviatoric path
        with the right tangent, so its first move lands near the target and the strain path is
        near the straight one: with Broyden's update alone, seeded by the isotropic estimate,
        the corrections of the first moves are detours whose history the incremental tangential
        law keeps (the lateral strain of the loose-3d lattice moved by 2 % on its first point)."""
        s = self.settings
        state, _ = self.relax()
        base = np.asarray(state["stress"], float)
        h = s.probe_strain * max(contact_strain, 1e-12)
        path = self.engine.save_state("probe")
        jac = np.empty((3, 3))
        for k in range(3):
            step = np.zeros(3)
            step[k] = h
            self.engine.move(step, self._move_steps(step, float(np.mean(base)), contact_strain))
            moved, _ = self.relax()
            jac[:, k] = (np.asarray(moved["stress"], float) - base) / h
            self.engine.load_state(path)
        self.jacobian = jac
        self.probed = True
        return jac

    # ------------------------------------------------------------------ public
    def solve(self, target, contact_strain: float) -> ServoReport:
        """Drive the cell to ``target`` (3,) [Pa]; ``contact_strain`` is the scale of the strain
        the contacts carry (overlap / diameter), which bounds a move and seeds J."""
        s = self.settings
        target = np.asarray(target, float)
        steps0 = self.engine.steps
        # the continuous path never holds the strain (a packing may creep at a held strain)
        state = self.engine.measure() if self.path == "continuous" else self.relax()[0]
        stress = np.asarray(state["stress"], float)
        if self.jacobian is None:
            self.jacobian = self._initial_jacobian(float(np.mean(stress)) if np.mean(stress) > 0 else float(np.mean(target)),
                                                   contact_strain)
        if self.path == "continuous":
            return self._solve_continuous(target, contact_strain, state, steps0)
        straight = self.path == "straight"
        start = self.engine.strain()
        start_file = self.engine.save_state("servo-start") if straight else None
        x = start.copy()  # cell strain of the state measured last
        moves = 0
        reason = ""
        errors = []
        while True:
            err = self._error(stress, target)
            errors.append(err)
            if err <= s.stress_tol and state["unbalanced"] <= s.force_tol:
                break
            if moves >= s.max_moves:
                reason = f"not converged after {moves} moves"
                break
            if len(errors) > s.stall_moves and min(errors[-s.stall_moves:]) > 0.5 * min(errors[:-s.stall_moves]):
                # the last trials did not halve the best error: beyond the strength of the
                # packing (every trial ends on the same stress plateau) there is no equilibrium
                reason = (f"no equilibrium: the stress error stalled at {min(errors):.3g} over the last "
                          f"{s.stall_moves} moves")
                break
            try:
                dstrain = np.linalg.solve(self.jacobian, target - stress)
            except np.linalg.LinAlgError:
                reason = "singular tangent stiffness"
                break
            limit = s.max_relative_step * max(contact_strain, 1e-12)
            big = float(np.max(np.abs(dstrain)))
            if not np.isfinite(big):
                reason = "non-finite strain step"
                break
            if big > limit:
                dstrain *= limit / big
            x_new = x + dstrain
            pressure = max(float(np.mean(stress)), float(np.mean(target)))
            if straight and moves > 0:
                # every trial is the straight strain path from the point's start (module docstring)
                self.engine.load_state(start_file)
                self.engine.move(x_new - start, self._move_steps(x_new - start, pressure, contact_strain))
            else:
                self.engine.move(dstrain, self._move_steps(dstrain, pressure, contact_strain))
            new_state, _ = self.relax()
            new_stress = np.asarray(new_state["stress"], float)
            dsig = new_stress - stress
            # Broyden's rank-one update of dσ/dε from the trial just made (not while the cell
            # is still a gas: a move that changed no stress says nothing about the stiffness)
            denom = float(dstrain @ dstrain)
            if denom > 0 and float(np.max(np.abs(dsig))) > 1e-9 * float(np.max(np.abs(target))):
                self.jacobian = self.jacobian + np.outer(dsig - self.jacobian @ dstrain, dstrain) / denom
            state, stress, x = new_state, new_stress, x_new
            moves += 1
        err = self._error(stress, target)
        converged = err <= s.stress_tol and state["unbalanced"] <= s.force_tol
        return ServoReport(converged, moves, self.engine.steps - steps0, err, float(state["unbalanced"]),
                           target.tolist(), np.asarray(stress).tolist(), self.engine.strain().tolist(),
                           float(state.get("sliding", 0.0)), int(state.get("contacts", 0)),
                           "" if converged else (reason or "criterion not met"), errors)

    def _solve_continuous(self, target, contact_strain, state, steps0) -> ServoReport:
        """The continuous path: chunks of ``relax_chunk`` steps, each a move of
        gain · J⁻¹ (σ_target − σ) (bounded by the inertial number) while the stress error is
        above ``stress_tol``, a held run once it is below; J is not updated (the stress of a
        chunk is not at equilibrium).  Stress control throughout, as in YADE's
        ``PeriTriaxController``: a packing that creeps or collapses at a held strain is followed."""
        s = self.settings
        stress = np.asarray(state["stress"], float)
        d = 2.0 * self.engine.mean_radius
        pressure = max(float(np.mean(np.abs(target))), 1.0)
        cap = s.inertial_number / (d * math.sqrt(self.engine.density / pressure)) * s.relax_chunk * self.engine.dt
        limit = s.max_relative_step * max(contact_strain, 1e-12)
        compliance = np.linalg.inv(self.jacobian)
        budget = s.max_steps
        start = self.engine.strain()
        errors, best = [], []
        chunks = 0
        reason = ""
        while True:
            err = self._error(stress, target)
            errors.append(err)
            best.append(min(best[-1], err) if best else err)
            if err <= s.stress_tol and state["unbalanced"] <= s.force_tol:
                break
            if self.engine.steps - steps0 >= budget:
                reason = f"not converged after {self.engine.steps - steps0} steps"
                break
            flow = float(np.max(np.abs(self.engine.strain() - start)))
            if flow > s.flow_strain:
                # under stress control a packing past its strength flows without end
                reason = (f"no equilibrium: the cell strained by {flow:.3g} (> flow_strain) with the "
                          f"stress error still {err:.3g}")
                break
            if err <= s.stress_tol:
                self.engine.run(s.relax_chunk)
            else:
                step = s.gain * (compliance @ (target - stress))
                big = float(np.max(np.abs(step)))
                if not np.isfinite(big):
                    reason = "non-finite strain step"
                    break
                if big > min(cap, limit):
                    step *= min(cap, limit) / big
                self.engine.move(step, s.relax_chunk, damped=True)
            chunks += 1
            state = self.engine.measure()
            stress = np.asarray(state["stress"], float)
        converged = not reason
        # the error history is kept every tenth chunk (it is long)
        return ServoReport(converged, chunks, self.engine.steps - steps0, err, float(state["unbalanced"]),
                           target.tolist(), stress.tolist(), self.engine.strain().tolist(),
                           float(state.get("sliding", 0.0)), int(state.get("contacts", 0)),
                           reason, errors[::10] + ([errors[-1]] if len(errors) % 10 != 1 else []))

