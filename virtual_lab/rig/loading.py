"""The loading chain of one cycle: timer → solenoid valve → hydraulics → triaxial cell → specimen.

::

    timer cam (pulse edges, switch jitter) → valve opening s(t) (or a servo's haversine demand)
    → ram force F_ram(t), coupled to the load path (specimen loading branch + cell + load cell),
      plus the seating load held through the ram
    → cell: F_dev = F_ram + W − p A_p + friction(v) → specimen: σ1 = σ3 + F_dev/A → ε1(t), ε3(t)
    → head movement = specimen shortening + cell compliance (static + bedding lag)

:meth:`LoadingChain.run` returns a :class:`~virtual_lab.rig.history.LoadHistory`; the specimen
(:class:`~virtual_lab.rig.cell_specimen.CellSpecimen`) is left in its state after the cycle.
The specimen is solved at ``specimen_points`` deviator levels along the loading and unloading
branches (one compiled stress path each) and its strain interpolated along the pulse by a
monotone cubic (PCHIP) in the force; the hydraulics see the specimen's loading branch as a
spline of force against ram displacement (``hardware.hydraulics.LoadPath``), solved on a
snapshot of the specimen.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..hardware.hydraulics import HydraulicParams, IdealRamHydraulics, LoadPath, RamHydraulics
from ..hardware.timer import CamTimer, SolenoidValve
from ..hardware.triaxial_cell import TriaxialCell
from ..hardware.validation import memo_on_array
from . import _chain_kernels as HK
from ._pchip import pchip
from .cell_specimen import CellSpecimen, specimen_failure
from .grid import _coefficients as grid_coefficients
from .grid import gradient, time_grid
from .history import LoadHistory

PULSE_START = 0.1  # [s] the cam closes 0.1 s into the recorded window (rest level before the pulse)
SHAPES = ("square", "haversine")


class LoadingChain:
    """Timer, valve, hydraulics and cell around a specimen.

    timer, valve, hydraulics, cell : the components (``virtual_lab.hardware.registry`` versions)
    load_cell_stiffness : axial stiffness of the load cell in the load path [N]
    rig : the ``[rig]`` settings (internal rate, specimen points, hydraulic solver and rtol)
    """

    def __init__(self, timer: CamTimer, valve: SolenoidValve, hydraulics: RamHydraulics, cell: TriaxialCell,
                 load_cell_stiffness: float, rig):
        self.timer, self.valve, self.cell = timer, valve, cell
        self.hydraulics = hydraulics.with_solver(rig.hydraulic_solver, rig.hydraulic_rtol)
        self.servo = IdealRamHydraulics(hydraulics.params)  # the servo valve of a haversine pulse
        self.load_cell_stiffness = float(load_cell_stiffness)
        self.rate = float(rig.internal_rate)
        self.specimen_points = int(rig.specimen_points)

    # ------------------------------------------------------------------ settings of a cycle
    def _weight_less_uplift(self, sigma3: float) -> float:
        """The force on the specimen of the unloaded piston at rest [N] (weight − uplift,
        ``TriaxialCell.force_on_specimen(0, σ3, 0)``), remembered for the last σ3 (bit for bit)
        and cell parameters: every cycle asks for it."""
        key = (self.cell.params, self.cell.fidelity, float(sigma3).hex())
        memo = self.__dict__.get("_w_memo")
        if memo is None or memo[0] != key:
            memo = self._w_memo = (key, self.cell.force_on_specimen(0.0, sigma3, 0.0).item())
        return memo[1]

    def rest_deviator(self, sigma3: float, contact_force: float | None = None) -> float:
        """Deviator force on the specimen at rest [N]: piston weight − uplift (clamped at zero when
        the uplift would lift the piston) plus the seating load held through the ram, if any."""
        rest = max(self._weight_less_uplift(sigma3), 0.0)
        return rest if contact_force is None else rest + contact_force

    def regulator_for(self, deviator: float, sigma3: float, area0: float) -> float:
        """Regulator pressure [Pa] that adds the cyclic deviator stress ``deviator`` [Pa] to the rest
        deviator: the ram adds ``deviator`` and, where the uplift exceeds the weight, first makes
        up the difference."""
        W = self._weight_less_uplift(sigma3)
        F_ram = deviator * area0 + max(-W, 0.0)
        return max(F_ram, 0.0) / self.hydraulics.params.ram_area

    def max_deviator(self, sigma3: float, area0: float) -> float:
        """Largest cyclic deviator stress [Pa] the station can apply: the inverse of
        :meth:`regulator_for` at the regulator's largest setting (``HydraulicParams.RANGES``)."""
        highest = HydraulicParams.RANGES["regulator_pressure"][1]
        W = self._weight_less_uplift(sigma3)
        return max(highest * self.hydraulics.params.ram_area - max(-W, 0.0), 0.0) / area0

    def _load_path(self, specimen: CellSpecimen, rest: float, F_max: float, n: int):
        """Loading branch of the specimen + cell compliance + load cell, solved on a snapshot of
        the specimen (restored afterwards): ram displacement x [m] against ram force [N]."""
        F_dev = np.linspace(rest, F_max, n)
        e1_rest = specimen.strain()[0]
        strains, k = specimen.solve_levels_restored(F_dev[1:])
        e1 = np.concatenate(([e1_rest], strains[:, 0]))
        F_dev = F_dev[:k + 1]
        u_s = (e1 - e1[0]) * specimen.height0
        u_c = np.asarray(self.cell.static_deflection(F_dev)) - float(np.asarray(self.cell.static_deflection(F_dev[0])))
        x = u_s + u_c + (F_dev - F_dev[0]) / self.load_cell_stiffness
        return x, F_dev - F_dev[0]

    # ------------------------------------------------------------------ the history after the ram
    def _compiled_cell(self) -> bool:
        """Whether the compiled passes cover the cell (the full cell of this module's version)."""
        return type(self.cell) is TriaxialCell and not self.cell.ideal

    def _force_constants(self, sigma3) -> tuple:
        """(W, p A_p, friction force, velocity band, sign law) of the compiled force pass."""
        P = self.cell.params
        fc = P.friction_force + P.friction_per_pressure * np.maximum(np.asarray(sigma3, float), 0.0)
        return (float(P.piston_head_weight), float(np.asarray(sigma3, float) * self.cell.piston_area), float(fc),
                float(P.friction_velocity_band), self.cell.friction_model == "sign")

    def _deviator_force(self, ram_force, contact_force, sigma3, v):
        """(F_ram, F_dev) [N]: the ram force with the seating load, the force on the specimen
        (``TriaxialCell.force_on_specimen``, clipped at zero): :func:`_chain_kernels.deviator_force`
        or, for another cell or a non-finite input, the numpy operations it repeats."""
        if self._compiled_cell():
            F_ram, F_dev = HK.deviator_force(np.ascontiguousarray(ram_force, dtype=float), float(contact_force),
                                             np.ascontiguousarray(v, dtype=float), *self._force_constants(sigma3))
            if F_ram.size == np.size(ram_force):
                return F_ram, F_dev
        F_ram = np.maximum(ram_force, 0.0) + contact_force
        return F_ram, np.maximum(self.cell.force_on_specimen(F_ram, sigma3, v), 0.0)

    def _velocity_and_forces(self, x_ram, t, ram_force, contact_force, sigma3):
        """(v, F_ram, F_dev): the ram's velocity ``gradient(x_ram, t)`` and :meth:`_deviator_force`
        on it; for the full cell on a grid with non-uniform steps one compiled call
        (:func:`_chain_kernels.velocity_and_forces`, the same doubles as the two)."""
        x_ram = np.asarray(x_ram, dtype=float)
        if self._compiled_cell() and x_ram.ndim == 1 and x_ram.shape == t.shape and x_ram.size >= 3:
            dx, a, b, c = memo_on_array(t, "gradient", grid_coefficients)
            if a is not None:
                v, F_ram, F_dev = HK.velocity_and_forces(
                    np.ascontiguousarray(x_ram, dtype=float), dx, a, b, c, np.ascontiguousarray(ram_force, dtype=float),
                    float(contact_force), *self._force_constants(sigma3))
                if F_ram.size == np.size(ram_force):
                    return v, F_ram, F_dev
                return (v, *self._deviator_force(ram_force, contact_force, sigma3, v))
        v = gradient(x_ram, t)
        return (v, *self._deviator_force(ram_force, contact_force, sigma3, v))

    def _tail(self, t, F_dev, eps1, sigma3, area, height0):
        """(σ1, cell deflection from its first sample, head movement) [Pa, m, m]: the stress on
        the section ``area``, ``TriaxialCell.compliance_history`` and the specimen's shortening
        (ε1 − ε1[0]) H0 added (:func:`_chain_kernels.history_tail`, or the numpy operations)."""
        if self._compiled_cell():
            P = self.cell.params
            h, decay, uniform = self.cell.bedding_steps(t)
            return HK.history_tail(np.ascontiguousarray(F_dev, dtype=float), np.ascontiguousarray(eps1, dtype=float),
                                   float(sigma3), float(area), float(height0), float(P.frame_compliance),
                                   float(P.seating_deflection), float(P.seating_force), float(P.bedding_compliance),
                                   float(P.bedding_time), h, decay, uniform)
        s1 = sigma3 + F_dev / area
        u_s = (eps1 - eps1[0]) * height0
        u_c = np.asarray(self.cell.compliance_history(t, F_dev), float)
        u_c = u_c - u_c[0]
        return s1, u_c, u_s + u_c

    # ------------------------------------------------------------------ one cycle
    def run(self, specimen: CellSpecimen, repetition: int, deviator: float, *, rest: float, contact_force: float,
            on_time: float, period: float, shape: str = "square", rng=None) -> LoadHistory:
        """One cycle of cyclic deviator stress ``deviator`` [Pa] above the rest deviator ``rest``
        [N] (with the seating load ``contact_force`` [N] held through the ram), the pulse
        ``on_time`` [s] in a window of ``period`` [s]; ``shape`` "square" (cam and valve) or
        "haversine" (a servo-controlled ram, AASHTO T 307); ``rng``: the timer's stream."""
        if shape not in SHAPES:
            raise InputError("shape", shape, "square or haversine")
        rate = self.rate
        n_t = int(round(period * rate))
        t = time_grid(n_t, rate)  # read-only, shared by the cycles (its constants derived once)
        area0 = specimen.area0
        on, off = self.timer.pulse(PULSE_START, on_time, rng)
        if shape == "haversine":
            # servo valve: the opening follows the haversine force demand exactly
            ph = np.clip((t - on) / on_time, 0.0, 1.0)
            opening = np.where((t >= on) & (t <= off), 0.5 * (1 - np.cos(2 * np.pi * ph)), 0.0)
            ram = self.servo
        else:
            opening = self.valve.schedule([on], [off], float(t[-1]) + 1.0 / rate)
            ram = self.hydraulics
        regulator = self.regulator_for(deviator, specimen.sigma3, area0)
        load_path = None
        if ram.fidelity != "ideal":
            # the hydraulics are coupled to the load path (specimen loading branch + cell + load cell)
            F_cap = regulator * ram.params.ram_area * 1.05 + rest + 1.0
            levels = max(8, self.specimen_points // 4)
            x_tab, F_tab = self._load_path(specimen, rest, F_cap, levels)
            if x_tab.size < 2 or x_tab[-1] <= 0:
                # the specimen cannot carry even the first load level above rest
                F_fail = rest + (F_cap - rest) / levels
                ev = specimen_failure(F_fail, on, repetition, specimen.sigma3, area0)
                return LoadHistory.failure(repetition, rate, F_fail / area0, [ev], specimen.strain(), specimen.area(),
                                           on, off, period)
            load_path = LoadPath(x_tab, F_tab)
        drive = ram.drive(t, opening, load_path, regulator)
        events = list(drive.events)
        # the seating (contact) load is applied through the ram, so the load cell sees it
        x_ram = drive.displacement
        v, F_ram, F_dev = self._velocity_and_forces(x_ram, t, drive.ram_force, contact_force, specimen.sigma3)
        # the specimen along the pulse: solves at deviator levels on the loading and unloading branches
        i_pk = int(np.argmax(F_dev))
        F_pk = float(F_dev[i_pk])
        npts = max(4, self.specimen_points // 2)
        lev_up = np.linspace(F_dev[0], F_pk, npts + 1)
        lev_dn = np.linspace(F_pk, F_dev[-1], npts + 1)[1:]
        e0 = np.array([specimen.strain()])
        up, k = specimen.solve_levels(lev_up[1:])
        if k < lev_up.size - 1:
            F = float(lev_up[1 + k])
            tf = float(t[min(np.searchsorted(np.maximum.accumulate(F_dev[: i_pk + 1]), F), i_pk)]) if i_pk > 0 else on
            events.append(specimen_failure(F, tf, repetition, specimen.sigma3, area0))
            return LoadHistory.failure(repetition, rate, F / area0, events, specimen.strain(), specimen.area(),
                                       on, off, period)
        dn, k = specimen.solve_levels(lev_dn)
        if k < lev_dn.size:  # unloading never fails an array; report if it does
            events.append(specimen_failure(float(lev_dn[k]), float(t[-1]), repetition, specimen.sigma3, area0))
            return LoadHistory.failure(repetition, rate, F_pk / area0, events, specimen.strain(), specimen.area(),
                                       on, off, period)
        e_up = np.vstack([e0, up])
        eps1, eps3, covered = HK.strains_along(F_dev, i_pk, F_pk, lev_up, lev_dn, e_up, dn)
        if not covered:
            eps1, eps3 = _strains_along(F_dev, i_pk, F_pk, lev_up, lev_dn, e_up, dn)
        # the empirical permanent strain of this cycle appears while the load is on
        d_perm = specimen.permanent_after(1) - specimen.eps_perm
        if d_perm:
            eps1 = eps1 + d_perm * np.clip((t - on) / on_time, 0.0, 1.0)
        specimen.count_cycles(1)
        area = specimen.area()
        s1, u_c, head = self._tail(t, F_dev, eps1, specimen.sigma3, area, specimen.height0)
        return LoadHistory(repetition, rate, t, F_ram, x_ram, v, F_dev, u_c, head, eps1, eps3, s1,
                           np.full(n_t, specimen.sigma3), on, off, period, F_pk / area0, specimen.strain(), area,
                           tuple(events))


def _strains_along(F_dev, i_pk, F_pk, lev_up, lev_dn, e_up, dn):
    """ε1, ε3 at every sample: PCHIP in the force through the solved levels, the loading branch
    up to the peak (in the running maximum of the force), the unloading branch after it (in the
    running minimum)."""
    n_t = F_dev.size
    e_dn = np.vstack([e_up[-1:], dn])
    eps1 = np.empty(n_t)
    eps3 = np.empty(n_t)
    for sl, lev, ee in ((slice(0, i_pk + 1), lev_up, e_up), (slice(i_pk, n_t), np.concatenate(([F_pk], lev_dn)), e_dn)):
        Fp = F_dev[sl]
        if sl.start == 0:
            Fq = np.maximum.accumulate(Fp)  # the loading branch is monotone by construction
            lv, e = lev, ee
        else:
            Fq = np.minimum.accumulate(Fp)
            lv, e = lev[::-1], ee[::-1]
        lv, idx = np.unique(lv, return_index=True)
        e = e[idx]
        for j, out in ((0, eps1), (1, eps3)):
            out[sl] = pchip(lv, e[:, j], np.clip(Fq, lv[0], lv[-1])) if lv.size > 1 else e[0, j]
    return eps1, eps3
