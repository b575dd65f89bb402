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

**Convergence criterion** (stated per point in :class:`ServoReport`): the point is converged when
the unbalanced-force ratio is at most ``force_tol`` **and** the largest stress error
max_i |σ_i − σ_target,i| is at most ``stress_tol`` · max_i |σ_target,i|.  A point that does not
meet both within ``max_moves`` moves is not converged: the model reports it as failed, with an
Event, and does not commit it.

The servo knows the engine only through ``measure()``, ``move(dstrain, steps)``, ``run(steps)``,
``strain()``, ``dt`` and ``mean_radius`` / ``density``, so it is tested on a stand-in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class ServoSettings:
    """Knobs of the servo (see the module docstring).  Stresses relative, strains absolute."""

    stress_tol: float = 1e-4
    force_tol: float = 1e-4
    max_moves: int = 40
    max_relax_steps: int = 20_000
    relax_chunk: int = 100
    inertial_number: float = 1e-3
    min_move_steps: int = 20
    #: largest strain of one move, relative to the current contact strain (Hertzian guard)
    max_relative_step: float = 0.5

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

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class Servo:
    engine: object
    settings: ServoSettings = field(default_factory=ServoSettings)
    #: tangent stiffness estimate dσ/dε (3, 3) [Pa], carried from point to point
    jacobian: np.ndarray | None = None

    # ------------------------------------------------------------------ pieces
    def _error(self, stress, target):
        scale = max(float(np.max(np.abs(target))), 1e-300)
        return float(np.max(np.abs(stress - target))) / scale

    def _move_steps(self, dstrain, pressure) -> int:
        """Time steps for a move of ``dstrain`` at a strain rate bounded by the inertial number
        I = ε̇ d √(ρ / p) (GDR MiDi 2004: I < 1e-3 is quasi-static)."""
        s = self.settings
        p = max(float(pressure), 1.0)
        d = 2.0 * self.engine.mean_radius
        rate = s.inertial_number / (d * math.sqrt(self.engine.density / p))
        steps = float(np.max(np.abs(dstrain))) / (rate * self.engine.dt)
        return max(s.min_move_steps, int(math.ceil(steps)))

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

    # ------------------------------------------------------------------ public
    def solve(self, target, contact_strain: float) -> ServoReport:
        """Drive the cell to ``target`` (3,) [Pa]; ``contact_strain`` is the scale of the strain
        the contacts carry (overlap / diameter), which bounds a move and seeds J."""
        s = self.settings
        target = np.asarray(target, float)
        steps0 = self.engine.steps
        state, _ = self.relax()
        stress = state["stress"]
        if self.jacobian is None:
            self.jacobian = self._initial_jacobian(float(np.mean(stress)) if np.mean(stress) > 0 else float(np.mean(target)),
                                                   contact_strain)
        moves = 0
        reason = ""
        while True:
            err = self._error(stress, target)
            if err <= s.stress_tol and state["unbalanced"] <= s.force_tol:
                break
            if moves >= s.max_moves:
                reason = f"not converged after {moves} moves"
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
            self.engine.move(dstrain, self._move_steps(dstrain, max(np.mean(stress), np.mean(target))))
            new_state, _ = self.relax()
            dsig = new_state["stress"] - stress
            # Broyden's rank-one update of dσ/dε from the move just made (not while the cell is
            # still a gas: a move that changed no stress says nothing about the stiffness)
            denom = float(dstrain @ dstrain)
            if denom > 0 and float(np.max(np.abs(dsig))) > 1e-9 * float(np.max(np.abs(target))):
                self.jacobian = self.jacobian + np.outer(dsig - self.jacobian @ dstrain, dstrain) / denom
            state, stress = new_state, new_state["stress"]
            moves += 1
        err = self._error(stress, target)
        converged = err <= s.stress_tol and state["unbalanced"] <= s.force_tol
        return ServoReport(converged, moves, self.engine.steps - steps0, err, float(state["unbalanced"]),
                           target.tolist(), np.asarray(stress).tolist(), self.engine.strain().tolist(),
                           float(state.get("sliding", 0.0)), int(state.get("contacts", 0)),
                           "" if converged else (reason or "criterion not met"))
