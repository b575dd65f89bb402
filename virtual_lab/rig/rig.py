"""The virtual rig: hardware composed around a specimen model; one loading cycle → one record entry.

Data flow of a recorded cycle (DESIGN.md "Data flow"):

timer cam → solenoid valve → restrictor + regulator → ram pressure → ram force F_ram
(coupled to the load path: specimen + cell compliance, so the rise depends on the soil)
→ triaxial cell: F_dev = F_ram + W − p A_p + friction → specimen σ1 = σ3 + F_dev/A → ε1, ε3
→ head movement = specimen shortening + cell compliance (static + dynamic)
→ load-cell bridge (sees F_ram) and deflection bridge (sees the head) → bridge balance units
(excitation, balance, shunt-calibration step) → galvanometers → paper → the reader.

A cycle that records nothing only advances the specimen (:meth:`Rig.advance`); a recorded
cycle runs the whole chain (:meth:`Rig.record_cycle`).  Each cycle's random numbers come from
``numpy.random.default_rng([seed, repetition])``, so a cycle's noise does not depend on which
other cycles were simulated.  The streams (:data:`STREAMS`): timer jitter, hydraulics, reader,
burette, and one per balance unit for its excitation drift, drawn on the fixed time grid of
``hardware.bridge_balance.DRIFT_GRID_STEP`` — so the drift of a cycle is the same whatever the
internal rate, and neither unit's draws shift the other's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..events import Event
from ..hardware.bridge_balance import DRIFT_GRID_STEP, make_bridge_balance
from ..hardware.burette import make_burette
from ..hardware.deflection import make_deflection_transducer
from ..hardware.galvanometer import Galvanometer
from ..hardware.hydraulics import IdealRamHydraulics, RamHydraulics
from ..hardware.load_cell import make_load_cell
from ..hardware.reader import IdealReader, Reader
from ..hardware.timer import IdealSolenoidValve, SolenoidValve
from ..hardware.triaxial_cell import IdealTriaxialCell, TriaxialCell
from ..hardware.visicorder import Channel as PaperChannel
from ..hardware.visicorder import Visicorder
from ..records import Calibration, Channel, CycleRecord, Reading, Specimen, TruthCycle
from ..records import Galvanometer as GalvoInfo
from ..records import make_flag
from ._pchip import pchip
from .rigfile import RigSpec

PULSE_START = 0.1  # [s] cam closes 0.1 s into the recorded window (rest level before the pulse)
CHANNELS = ("load", "deflection")
#: random stream of each noise source of a recorded cycle: numpy.random.default_rng([seed, repetition, stream])
#: (the engine's readings between records use stream 7)
STREAMS = {"timer": 0, "hydraulics": 1, "reader": 2, "burette": 3, "excitation.load": 4, "excitation.deflection": 5}


def shunt_window(pulse_end, period):
    """Times [s] of the shunt-calibration step: the middle fifth of the rest period."""
    rest = period - pulse_end
    return pulse_end + 0.4 * rest, pulse_end + 0.6 * rest


@dataclass
class CycleResult:
    """What one cycle produced."""

    repetition: int
    cycle: CycleRecord | None
    truth: TruthCycle | None
    reading: Reading | None
    events: list[Event] = field(default_factory=list)
    failed: bool = False
    peak_deviator: float = 0.0  # [Pa]
    strain: tuple[float, float] = (0.0, 0.0)  # ε1, ε3 after the cycle (from the hydrostatic state)


class LoadPath:
    """Force [N] of the load path (specimen + cell + load cell) against ram displacement [m]:
    a C² cubic spline of the specimen's loading branch, linear beyond its ends, with its
    analytic tangent stiffness (the stiff hydraulic ODE needs a smooth right-hand side)."""

    def __init__(self, x, F):
        from scipy.interpolate import CubicSpline

        self.x_end = float(x[-1])
        self.spline = CubicSpline(x, F, bc_type="natural")
        self.dspline = self.spline.derivative()
        self.F_end = float(F[-1])
        self.k_end = float(self.dspline(self.x_end))
        self.k_0 = float(self.dspline(0.0))

    def __call__(self, x):
        x = np.asarray(x, float)
        inside = self.spline(np.clip(x, 0.0, self.x_end))
        return np.where(x > self.x_end, self.F_end + self.k_end * (x - self.x_end), np.where(x < 0, self.k_0 * x, inside))

    def tangent(self, x):
        x = np.asarray(x, float)
        inside = self.dspline(np.clip(x, 0.0, self.x_end))
        return np.maximum(np.where(x > self.x_end, self.k_end, np.where(x < 0, self.k_0, inside)), 0.0)


class Rig:
    """A modelled rig around a specimen model (P = 1 parameter set).

    spec      : validated rig file (:func:`~virtual_lab.rig.rigfile.load_rig`)
    specimen  : a specimen model of ``virtual_lab.specimen`` (consistent, published or the
                deformation hypothesis) — it must carry unloading for repeated cycles
    sigma3    : confining pressure [Pa]
    seed      : integer seed of every noise source
    """

    def __init__(self, spec: RigSpec, specimen, sigma3: float, seed: int = 0):
        if getattr(specimen, "formulation", "") == "published":
            raise InputError("formulation", "published", "consistent (or the deformation hypothesis) in a rig: "
                             "every load cycle unloads the specimen, which the report's equations do not cover")
        if getattr(specimen, "P", 1) != 1:
            raise InputError("specimen", f"{specimen.P} parameter sets", "one parameter set per rig")
        if not (np.isfinite(sigma3) and sigma3 >= 0):
            raise InputError("sigma3", sigma3, "a confining pressure >= 0 [Pa]")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError("seed", seed, "an integer >= 0")
        self.spec = spec
        self.specimen = specimen
        self.sigma3 = float(sigma3)
        self.seed = int(seed)
        P = spec.params
        fid = spec.fidelity
        self.fidelity = dict(fid)
        self.rig = P["rig"]
        self.cell_params = P["cell"]
        self.cell = IdealTriaxialCell(P["cell"]) if fid["cell"] == "ideal" else TriaxialCell(P["cell"])
        self.valve = IdealSolenoidValve(P["valve"]) if fid["valve"] == "ideal" else SolenoidValve(P["valve"])
        self.load_cell = make_load_cell(P["load_cell"], fid["load_cell"])
        self.deflection = make_deflection_transducer(P["deflection"], fid["deflection"])
        self.balance = {c: make_bridge_balance(P[f"balance.{c}"], fid["balance"]) for c in CHANNELS}
        gfid = fid["galvanometer"]
        self.galvos = {c: Galvanometer(P[f"galvanometer.{c}"], fidelity=gfid) for c in CHANNELS}
        # the paper's fidelity (unbounded or clipped at the edges) and the galvanometers' (full
        # dynamics, static gain or ideal) are set independently
        self.paper_fidelity = "ideal" if fid["visicorder"] == "ideal" else "full"
        self.visicorder = Visicorder(
            {i + 1: PaperChannel(self.galvos[c], P[f"trace.{c}"].zero_position, P[f"trace.{c}"].trace_width, c)
             for i, c in enumerate(CHANNELS)},
            P["visicorder"], fidelity=self.paper_fidelity, galvanometer_fidelity=gfid)
        self.reader = IdealReader() if fid["reader"] == "ideal" else Reader(P["reader"])
        self.burette = make_burette(P["burette"], fid["burette"])
        self.timer_params = P["timer"]
        self.period = float(self.timer_params.period)
        self.on_time = float(self.timer_params.on_time)
        if self.period < PULSE_START + self.on_time + 0.2:
            raise InputError("timer", self.period, f"a cycle period >= {PULSE_START + self.on_time + 0.2:.3f} s (pulse + recovery)")
        self.area0 = math.pi * self.cell_params.specimen_diameter**2 / 4.0
        self.height0 = self.cell_params.specimen_height
        self.volume0 = self.area0 * self.height0
        self.repetition = 0
        self.failed = False
        self.events: list[Event] = []
        self.eps_perm = 0.0
        self.perm_law = None
        self.perm_base = 0.0
        self.perm_n = 0
        self.pore_shift = 0.0
        self.contact = 0.0
        ok = specimen.hydrostatic(self.sigma3)
        if not np.all(ok):
            raise InputError("sigma3", self.sigma3, "a confining pressure the specimen can carry")
        self.eps_ref = specimen.eps.copy()
        self.deviator_rest = max(self.cell.force_on_specimen(0.0, self.sigma3, 0.0).item(), 0.0)
        self._solve_deviator(self.deviator_rest)
        self._calibrate()

    # ------------------------------------------------------------------ bookkeeping
    def strain(self):
        """ε1, ε3 of the specimen from the initial hydrostatic state, compression positive;
        ε1 includes the empirical permanent strain of :meth:`set_permanent_law` if any."""
        e = self.specimen.eps[0] - self.eps_ref[0]
        return float(e[0]) + self.eps_perm, float(e[1])

    # ------------------------------------------------------------------ protocol controls
    def set_permanent_law(self, a, b):
        """Empirical permanent axial strain ε_p = a N^b over the load cycles N counted from
        now (Monismith, Ogawa & Freeme 1975, TRR 537; the particulate arrays shake down to
        zero permanent strain after a few cycles, so real soils' accumulation is added)."""
        if not (0 <= a < 1 and 0 <= b <= 1):
            raise InputError("permanent", (a, b), "0 <= a < 1 and 0 <= b <= 1")
        self.perm_law = (float(a), float(b))
        self.perm_base = self.eps_perm
        self.perm_n = 0

    def _perm_after(self, n_more):
        if self.perm_law is None:
            return self.eps_perm
        a, b = self.perm_law
        return self.perm_base + a * (self.perm_n + n_more) ** b

    def set_pore_pressures(self, u_a, u_w, chi):
        """Bishop's effective stress (Eq 5.1): the specimen carries σ' = σ − u_a + χ(u_a − u_w)."""
        if not (0 <= chi <= 1):
            raise InputError("chi", chi, "0 <= chi <= 1")
        self.pore_shift = -float(u_a) + float(chi) * (float(u_a) - float(u_w))
        self._solve_deviator(self.deviator_rest)

    def set_confining(self, sigma3):
        """Change the confining pressure (hydrostatic increment, rest deviator kept)."""
        if not (np.isfinite(sigma3) and sigma3 >= 0):
            raise InputError("sigma3", sigma3, "a confining pressure >= 0 [Pa]")
        self.sigma3 = float(sigma3)
        self.deviator_rest = max(self.cell.force_on_specimen(0.0, self.sigma3, 0.0).item(), 0.0) + self.contact * self.area0
        if not self._solve_deviator(self.deviator_rest):
            self._fail(self.deviator_rest, None)
            return False
        return True

    def set_contact(self, contact):
        """Seating (contact) deviator held during rest [Pa] (AASHTO T 307: 10 % of the
        maximum axial stress)."""
        self.contact = float(contact)
        return self.set_confining(self.sigma3)

    def area(self):
        """Current cross-section V/H [m²] (compression positive strains)."""
        e1, e3 = self.strain()
        return self.area0 * (1.0 - e1 - 2.0 * e3) / (1.0 - e1)

    def _solve_deviator(self, F_dev):
        s3 = self.sigma3 + self.pore_shift
        s1 = s3 + F_dev / self.area0
        if s3 < 0 or s1 < 0:
            return False
        ok = self.specimen.solve_stress(s1, s3)
        return bool(np.all(ok))

    def _solve_levels(self, F_levels):
        """Solve the specimen at the deviator forces ``F_levels`` [N] one after the other (the
        history carried from level to level); returns (strains (n, 2) as :meth:`strain` gives
        them after each level, n) with n <= len(F_levels) the levels carried — the path stops
        before the first it cannot carry.  One compiled call where the specimen offers
        ``solve_stress_path`` (the consistent model), a loop of :meth:`_solve_deviator` otherwise."""
        F_levels = np.asarray(F_levels, float)
        s3 = self.sigma3 + self.pore_shift
        s1 = s3 + F_levels / self.area0
        bad = np.flatnonzero((s1 < 0) | (s3 < 0) | ~np.isfinite(s1))
        m = int(bad[0]) if bad.size else F_levels.size
        path = getattr(self.specimen, "solve_stress_path", None)
        if path is not None and getattr(self.specimen, "P", 1) == 1:
            eps, n = path(s1[:m], np.full(m, s3))
            e = eps[:, 0, :] - self.eps_ref[0]
            out = np.column_stack([e[:, 0] + self.eps_perm, e[:, 1]]) if n else np.zeros((0, 2))
            return out, int(n)
        out = []
        for F in F_levels[:m]:
            if not self._solve_deviator(F):
                break
            out.append(self.strain())
        return np.array(out, float).reshape(len(out), 2), len(out)

    def _rng(self, repetition, stream):
        return np.random.default_rng([self.seed, int(repetition), stream])

    def excitation(self, channel, repetition, t):
        """Bridge excitation [V] of a balance unit (``"load"`` or ``"deflection"``) at the times t
        [s] of a recorded cycle: regulation error and the drift drawn on the fixed grid of
        DRIFT_GRID_STEP from the unit's own stream (independent of the internal rate and of the
        other unit)."""
        bal = self.balance[channel]
        return bal.excitation(t, rng=self._rng(repetition, STREAMS[f"excitation.{channel}"]), grid_step=DRIFT_GRID_STEP)

    # ------------------------------------------------------------------ calibration sheet
    def _calibrate(self):
        """The calibration sheet an operator would hold: nominal static sensitivities."""
        self.channels = {}
        lc, dt = self.load_cell, self.deflection
        for c, tr, qty in (("load", lc, "force"), ("deflection", dt, "displacement")):
            bal = self.balance[c]
            exc = bal.params.nominal_excitation
            galvo = self.galvos[c]
            sens = float(tr.ratio_sensitivity()) * exc / bal.params.attenuation * float(galvo.gain)
            step = float(bal.calibration_step_voltage(tr.bridge, exc)) * float(galvo.gain)
            equiv = float(bal.equivalent_measurand(tr))
            gp = self.spec.params[f"galvanometer.{c}"]
            cal = Calibration(sensitivity=abs(sens), zero_offset=self.spec.params[f"trace.{c}"].zero_position,
                              shunt_value=abs(equiv), shunt_step=abs(step), excitation=exc,
                              note="nominal static calibration of the virtual rig")
            if sens < 0:
                raise InputError(f"{c}.sensitivity", sens, "a positive trace sensitivity (check the bridge wiring)")
            self.channels[c] = Channel(c, qty, cal, GalvoInfo(f"virtual {gp.natural_frequency:g} Hz", gp.natural_frequency, gp.damping_ratio),
                                       description="load cell on the ram piston (measures the ram force)" if c == "load"
                                       else "cantilever deflection transducer on the loading head")

    #: caliche gravel of report 99-1 Ch. IV: maximum dry unit weight 135.4 pcf at the optimum
    #: water content 6.8 % (Test Method Tex-113-E, revised), specific gravity 2.653
    DRY_UNIT_WEIGHT = 135.4 * 0.45359237 / 0.3048**3  # [kg/m^3]
    WATER_CONTENT = 0.068
    SPECIFIC_GRAVITY = 2.653

    def specimen_block(self):
        return Specimen(height=self.height0, diameter=self.cell_params.specimen_diameter,
                        dry_mass=self.DRY_UNIT_WEIGHT * self.volume0,
                        description=f"virtual particulate specimen ({type(self.specimen).__name__}); soil data of "
                                    "report 99-1 Ch. IV: 135.4 pcf dry at w = 6.8 %, Gs = 2.653")

    # ------------------------------------------------------------------ one cycle
    def regulator_for(self, deviator):
        """Regulator pressure [Pa] that adds a cyclic deviator stress [Pa] to the rest
        deviator (set on the dummy cell during warm-up)."""
        # the cyclic deviator rides on the rest deviator (weight − uplift, clamped at zero when
        # the uplift would lift the piston, plus any contact load): the ram adds ``deviator``
        # and, where the uplift exceeds the weight, first makes up the difference
        W = self.cell.force_on_specimen(0.0, self.sigma3, 0.0).item()  # weight − uplift
        F_ram = deviator * self.area0 + max(-W, 0.0)
        return max(F_ram, 0.0) / self.spec.params["hydraulics"].ram_area

    def advance(self, deviator, n=1):
        """Unrecorded cycles: only the specimen moves (peak deviator then rest), no instruments.
        Returns the number of cycles carried (fewer than n if the specimen failed)."""
        done = 0
        for _ in range(int(n)):
            if self.failed:
                break
            self.repetition += 1
            if not self._solve_deviator(self.deviator_rest + deviator * self.area0):
                self._fail(self.deviator_rest + deviator * self.area0, None)
                break
            self._solve_deviator(self.deviator_rest)
            self._count_cycles(1)
            done += 1
        return done

    def jump(self, n):
        """Skip n cycles of a shaken-down specimen in closed form: the contact state repeats
        each cycle, so only the counters and the empirical permanent strain move."""
        n = int(n)
        self.repetition += n
        self._count_cycles(n)

    def _count_cycles(self, n):
        if self.perm_law is not None:
            self.eps_perm = self._perm_after(n)
            self.perm_n += n

    def state_key(self):
        """Specimen state summary used to detect shakedown (strains and contact forces)."""
        e = self.specimen.eps[0].copy()
        return e

    def _fail(self, F, t):
        self.failed = True
        ev = Event("specimen_failure", time=t, step=self.repetition,
                   values={"sigma1": self.sigma3 + F / self.area0, "sigma3": self.sigma3, "repetition": self.repetition},
                   detail="the specimen cannot carry the deviator (sliding / collapse)")
        self.events.append(ev)
        return ev

    def _load_table(self, F_max, n):
        """Loading branch of the specimen + cell compliance for the hydraulic coupling: on a
        snapshot (restored afterwards) — ram displacement x [m] vs ram force [N]."""
        snap = self.specimen.snapshot()
        F_dev = np.linspace(self.deviator_rest, F_max, n)
        e1_rest = self.strain()[0]
        strains, k = self._solve_levels(F_dev[1:])
        self.specimen.restore(snap, np.ones(1, bool))
        e1 = np.r_[e1_rest, strains[:, 0]]
        F_dev = F_dev[:k + 1]
        u_s = (e1 - e1[0]) * self.height0
        u_c = np.asarray(self.cell.static_deflection(F_dev)) - float(np.asarray(self.cell.static_deflection(F_dev[0])))
        x = u_s + u_c + (F_dev - F_dev[0]) / self.load_cell.axial_stiffness
        return x, F_dev - F_dev[0]

    def record_cycle(self, deviator, record=True, on_time=None, off_time=None, shape="square", label=None):
        """Run one cycle with cyclic deviator ``deviator`` [Pa] (above the rest/contact
        deviator) through the whole chain.  ``shape="haversine"`` drives the ram with a
        servo-controlled haversine force (AASHTO T 307) instead of the cam and valve."""
        if self.failed:
            raise InputError("specimen", "failed", "a specimen that has not failed")
        if not (np.isfinite(deviator) and deviator >= 0):
            raise InputError("deviator", deviator, "a cyclic deviator stress >= 0 [Pa]")
        self.repetition += 1
        rep = self.repetition
        events = []
        rate = self.rig.internal_rate
        on_t = self.on_time if on_time is None else float(on_time)
        period = self.period if off_time is None else on_t + float(off_time)
        if period < PULSE_START + on_t + 0.2 or on_t <= 0:
            raise InputError("timing", (on_t, period - on_t), f"on > 0 and on + off >= on + {PULSE_START + 0.2:g} s")
        n_t = int(round(period * rate))
        t = np.arange(n_t) / rate
        rng_t, rng_r, rng_b = (self._rng(rep, STREAMS[k]) for k in ("timer", "reader", "burette"))
        # timer and valve: the cam closes at PULSE_START (+ microswitch jitter)
        jit = self.timer_params.switch_jitter
        on = PULSE_START + (rng_t.uniform(-jit, jit) if jit > 0 and self.fidelity["timer"] != "ideal" else 0.0)
        off = on + on_t
        if shape == "haversine":
            # servo valve: the opening follows the haversine force demand exactly
            ph = np.clip((t - on) / on_t, 0.0, 1.0)
            schedule = np.where((t >= on) & (t <= off), 0.5 * (1 - np.cos(2 * np.pi * ph)), 0.0)
        elif shape == "square":
            schedule = self.valve.schedule([on], [off], float(t[-1]) + 1.0 / rate)
        else:
            raise InputError("shape", shape, "square or haversine")
        # hydraulics coupled to the load path (specimen loading branch + cell + load cell)
        hp = dataclasses.replace(self.spec.params["hydraulics"], regulator_pressure=self.regulator_for(deviator))
        servo = self.fidelity["hydraulics"] == "ideal" or shape == "haversine"
        if not servo:
            F_cap = hp.regulator_pressure * hp.ram_area * 1.05 + self.deviator_rest + 1.0
            x_tab, F_tab = self._load_table(F_cap, max(8, self.rig.specimen_points // 4))
            if x_tab.size < 2 or x_tab[-1] <= 0:
                # the specimen cannot carry even the first load level above rest
                F_fail = self.deviator_rest + (F_cap - self.deviator_rest) / max(8, self.rig.specimen_points // 4)
                ev = self._fail(F_fail, on)
                return CycleResult(rep, None, None, None, [ev], failed=True, peak_deviator=F_fail / self.area0)
        if servo:
            resp = IdealRamHydraulics(hp).simulate(t, schedule, 1.0)
            F_ram = np.asarray(resp.ram_force, float)
            x_ram = np.zeros_like(t)  # the servo ram's motion is not modelled (no piston friction)
        else:
            resp_load = LoadPath(x_tab, F_tab)
            load = resp_load
            if self.rig.hydraulic_solver == "trapezoid":
                from ._fast_hydraulics import simulate_fast

                F_ram, x_ram = simulate_fast(t, schedule(t), hp, load)
                resp = None
            else:
                resp = RamHydraulics(hp).simulate(t, schedule, load, rtol=self.rig.hydraulic_rtol)
                F_ram = np.asarray(resp.ram_force, float)
                x_ram = np.asarray(resp.displacement, float)
                events.extend(getattr(resp, "events", ()))
        # the seating (contact) load is applied through the ram, so the load cell sees it
        F_ram = np.maximum(F_ram, 0.0) + self.contact * self.area0
        v = np.gradient(x_ram, t)
        F_dev = np.maximum(self.cell.force_on_specimen(F_ram, self.sigma3, v), 0.0)
        # specimen along the pulse: solves at stress levels on the loading and unloading branches
        i_pk = int(np.argmax(F_dev))
        F_pk = float(F_dev[i_pk])
        npts = max(4, self.rig.specimen_points // 2)
        lev_up = np.linspace(F_dev[0], F_pk, npts + 1)
        lev_dn = np.linspace(F_pk, F_dev[-1], npts + 1)[1:]
        e0 = np.array([self.strain()])
        up, k = self._solve_levels(lev_up[1:])
        if k < lev_up.size - 1:
            F = float(lev_up[1 + k])
            tf = float(t[min(np.searchsorted(np.maximum.accumulate(F_dev[: i_pk + 1]), F), i_pk)]) if i_pk > 0 else on
            events.append(self._fail(F, tf))
            self.events.extend(e for e in events if e not in self.events)
            return CycleResult(rep, None, None, None, events, failed=True, peak_deviator=F / self.area0)
        dn, k = self._solve_levels(lev_dn)
        if k < lev_dn.size:  # unloading never fails an array; report if it does
            events.append(self._fail(float(lev_dn[k]), float(t[-1])))
            self.events.extend(e for e in events if e not in self.events)
            return CycleResult(rep, None, None, None, events, failed=True, peak_deviator=F_pk / self.area0)
        e_up = np.vstack([e0, up])
        e_dn = np.vstack([e_up[-1:], dn])
        eps1 = np.empty(n_t)
        eps3 = np.empty(n_t)
        for sl, lev, ee in ((slice(0, i_pk + 1), lev_up, e_up), (slice(i_pk, n_t), np.r_[F_pk, lev_dn], e_dn)):
            Fp = F_dev[sl]
            if sl.start == 0:
                # running maximum: the loading branch is monotone by construction
                Fq = np.maximum.accumulate(Fp)
                lv, e = lev, ee
            else:
                Fq = np.minimum.accumulate(Fp)
                lv, e = lev[::-1], ee[::-1]
            lv, idx = np.unique(lv, return_index=True)
            e = e[idx]
            for j, out in ((0, eps1), (1, eps3)):
                out[sl] = pchip(lv, e[:, j], np.clip(Fq, lv[0], lv[-1])) if lv.size > 1 else e[0, j]
        # the empirical permanent strain of this cycle appears while the load is on
        d_perm = self._perm_after(1) - self.eps_perm
        if d_perm:
            eps1 = eps1 + d_perm * np.clip((t - on) / on_t, 0.0, 1.0)
        self._count_cycles(1)
        s1 = self.sigma3 + F_dev / self.area()
        u_s = (eps1 - eps1[0]) * self.height0
        if hasattr(self.cell, "compliance_history"):
            u_c = np.asarray(self.cell.compliance_history(t, F_dev), float)
            u_c = u_c - u_c[0]
        else:
            u_c = np.zeros(n_t)
        head = u_s + u_c
        if not record:
            return CycleResult(rep, None, None, None, events, peak_deviator=F_pk / self.area0, strain=self.strain())
        # bridges and balance units; the shunt-calibration step sits in the middle of the
        # rest period (the operator switches it while the specimen is unloaded)
        sh0, sh1 = shunt_window(off, period)
        volts = {}
        for c, tr, meas in (("load", self.load_cell, F_ram), ("deflection", self.deflection, head)):
            bal = self.balance[c]
            exc = self.excitation(c, rep, t)
            # the operator balances each bridge with the transducer unloaded (no ram force, the
            # head at its seated position): a seating/contact load then shows on the trace
            setting, evs = bal.balance(float(np.asarray(tr.ratio(np.zeros(1)), float)[0]))
            r = np.asarray(tr.ratio(meas), float)
            events.extend(evs)
            u = np.asarray(bal.output(r, exc, setting), float)
            volts[c] = bal.add_calibration_step(t, u, sh0, sh1, tr.bridge, exc)
        paper = self.visicorder.record(t, {1: volts["load"], 2: volts["deflection"]})
        events.extend(paper.events)
        read = self.reader.read(paper, rng=rng_r) if isinstance(self.reader, Reader) else self.reader.read(paper)
        rt = read[1].time
        traces = {"load": np.asarray(read[1].position, float), "deflection": np.asarray(read[2].position, float)}
        flags = []
        for i, c in enumerate(CHANNELS):
            if np.any(read[i + 1].off_paper):
                flags.append(make_flag("trace_off_paper", c, "the light spot left the paper during this cycle"))
        cyc = CycleRecord(rep, np.asarray(rt, float), traces, np.asarray(paper.timing_lines, float), flags,
                          label=label if label is not None else f"repetition {rep}")
        idx = np.clip(np.round(np.asarray(rt) * rate).astype(int), 0, n_t - 1)
        truth = TruthCycle(F_dev[idx], s1[idx], np.full(idx.size, self.sigma3), eps1[idx], eps3[idx], head[idx])
        e1, e3 = self.strain()
        ev_vol = e1 + 2 * e3
        water = float(self.burette.reading(self.volume0 * ev_vol, rng=rng_b))
        air = float(self.burette.reading(0.0, rng=rng_b, phase="air"))
        reading = Reading(rep, burette_water=water, burette_air=air, dial_height=self.height0 * (1 - e1),
                          label="after the cycle")
        for ev in events:
            self.events.append(ev)
        return CycleResult(rep, cyc, truth, reading, events, peak_deviator=F_pk / self.area0, strain=(e1, e3))
