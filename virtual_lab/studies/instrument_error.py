"""``virtual-lab study instrument-error [--samples N] [--seed K]``: the error budget of the
1966 instrument chain for the reduced resilient modulus and the shape of the stress–strain curve.

Scene
-----
``rigs/tti-1966.toml`` (every component at full fidelity), the face-centred cubic specimen of
the 1966 protocols (E = 10e6 psi, ν = 0.2, f = 0.5, r = 0.1 in, consistent formulation),
σ3 = 10 psi, a 30-psi square pulse (0.2 s on, 1.8 s off), recorded after five shakedown cycles;
reduced by ``virtual_lab.reduction`` with the operator's data sheet (the nominal calibration
of the rig: the ``tti-1966.toml`` values, the static cell calibration, the nominal cell).

What each sample computes (speed)
---------------------------------
A recorded cycle of the rig costs 0.01–0.4 s, mostly the hydraulics and the specimen solves.
None of the error sources here changes the force the ram puts on the load path, so the loading
chain runs **once**: ``Rig.load_cycle`` of the scene gives its ``LoadHistory`` (the seam of the
rig, ``virtual_lab.rig.history``: time, ram force and velocity, deviator force, cell deflection,
head movement, strains at the internal rate).  Each sample then runs the rig's own measurement
chain (``virtual_lab.rig.measurement.MeasurementChain``, built from the rig file with the sample's
values by ``RigSpec.replace``: bridges, balance units with regulation, drift, balance and shunt
step, galvanometers and paper, the reader, the burette) on that history, and the batch is
reduced by one ``reduce_record`` (a record of one cycle per sample).  At the nominal parameters
and the same seed the sample is the rig's own recorded cycle, bit for bit (a test checks it).

Approximation (documented, second order): parameters of the cell that change the force on the
specimen — piston friction and the piston area the cell pressure pushes on (uplift) — change
the deviator force by ΔF (computed exactly from the captured ram force and velocity); the
specimen's strain is moved by ΔF/(A0 M) with M the specimen's true resilient modulus (its
secant compliance instead of re-solving the contact lattice), and the cell deflection by the
static law at the new force plus the bedding lag of the captured force (:func:`sample_history`).  The reduced force error ΔF/F is
exact; what is approximate is only the specimen's own response to a force change of ~0.1 %,
which moves the *true* modulus by a second-order amount.  Compliance parameters (frame,
bedding) enter linearly in the head movement and are exact.

Method
------
* Parameter table (:data:`PARAMETERS`): name, rig-file key path (or ``reduction.<option>`` for
  a choice of the data reduction), nominal value, low/high, kind — ``uniform`` (sampled in the
  Monte Carlo), ``setting`` (a choice of the operator: paper speed, reading resolution, burette
  graduation; one-at-a-time only) or ``switch`` (an effect on/off; one-at-a-time only) — and the
  source of the range.
* One-at-a-time (OAT): each parameter at its low and its high, everything else nominal, with
  ``replicates`` common random-number seeds (the same reader and drift draws at low, nominal and
  high), the change of the error averaged over the replicates.
* Monte Carlo: N parameter vectors and N seeds drawn from one ``numpy.random.default_rng(seed)``
  before any task is made; tasks are batches of ``batch`` samples; every executor gives the same
  numbers bit for bit.  The variance share of a parameter is its first-order index
  Var(E[y | x_i]) / Var(y), estimated from the sample by the conditional means in equal-count
  bins of x_i (~√N/2 bins); the rest (interactions and the random draws of the reader error,
  drift and burette) is reported as the residual.

Quantities: y = reduced resilient modulus error e_M = M_r,reduced / M_r,true − 1 (truth of the
same sample, on the same definitions as ``reduction.compare_with_truth``); curve shape
s = R_red / R_true − 1 with R = M_sec(50 %) / M_sec(100 %) the ratio of the secant moduli of the
loading branch at half and at the full cyclic deviator; and the RMS strain error along the
loading branch at the same deviator, relative to the peak strain.

Outputs: ``parameters.csv/.md``, ``error_budget.csv/.md``, ``oat.csv``, ``mc_samples.csv``,
``tornado.png``, ``mc_histogram.png``, ``summary.md``.  docs/studies.md gives the measured figures.

References
----------
Report 99-1 (Armstrong & Dunlap 1966), Ch. IV "Measuring system" (bridges, balance units,
Visicorder), "Triaxial compression cells"; Ch. V "Elastic Strain in the Triaxial Cell" (static
calibration). A. Saltelli et al., *Global Sensitivity Analysis: The Primer*, Wiley 2008, ch. 1 and
4 (one-at-a-time screening, first-order variance shares). JCGM 101:2008 (GUM Supplement 1:
propagation of distributions by a Monte Carlo method). E. O. Doebelin, *Measurement Systems*, 4th
ed., 1990, §3.3 and §10.2 (second-order instruments, galvanometers).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .executors import run_tasks
from .output import TIMINGS, StudyOutput

from ..constants import INCH, PSI
from ..constants import POUND_FORCE as LBF
CM3 = 1e-6
ROOT = Path(__file__).resolve().parents[2]
RIG_FILE = ROOT / "rigs" / "tti-1966.toml"

#: the scene: specimen of the 1966 protocols, stresses of the repetitive test
SCENE = {"sigma3 [Pa]": 10 * PSI, "deviator [Pa]": 30 * PSI, "shakedown cycles": 5, "base seed": 0,
         "specimen": {"array": "fcc", "formulation": "consistent", "E [Pa]": 10e6 * PSI, "nu": 0.2, "f": 0.5,
                      "r [m]": 0.1 * INCH}}
#: the versions a switch of the kind "fidelity.<component>" selects: switch value -> version
SWITCH_VERSIONS = {"bridge_nonlinearity": {0.0: "linear", 1.0: "full"}}


@dataclass(frozen=True)
class Parameter:
    """One error source.

    name    : short name (the study's --parameters use it)
    key     : rig-file key path (``table.field``; several joined by ``+``), ``fidelity.<component>``,
              or ``reduction.<option>`` (a choice of the data reduction)
    nominal, low, high : values in SI (switches: 1 = nominal effect, 0 = the alternative)
    kind    : ``"uniform"`` (Monte Carlo: uniform on [low, high]), ``"setting"``, ``"switch"``
    unit, scale : display unit and the SI value of one display unit
    source  : where the nominal value and the range come from
    """

    name: str
    key: str
    nominal: float
    low: float
    high: float
    kind: str
    unit: str
    scale: float
    source: str
    low_label: str = ""
    high_label: str = ""

    def shown(self, v):
        return v / self.scale


PARAMETERS: tuple[Parameter, ...] = (
    Parameter("galvo_load_fn", "galvanometer.load.natural_frequency", 100.0, 90.0, 110.0, "uniform", "Hz", 1.0,
              "rig file 100 Hz (assumed M100-class); ±10 % assumed: rated f_n is nominal, suspension and fluid vary"),
    Parameter("galvo_defl_fn", "galvanometer.deflection.natural_frequency", 40.0, 36.0, 44.0, "uniform", "Hz", 1.0,
              "rig file 40 Hz (assumed); ±10 % assumed as for the load galvanometer"),
    Parameter("galvo_load_zeta", "galvanometer.load.damping_ratio", 0.64, 0.54, 0.74, "uniform", "-", 1.0,
              "rig file 0.64 (fluid damping near optimum, Doebelin 1990 sec. 10.2); ±0.1 assumed: silicone "
              "viscosity with the magnet-block temperature"),
    Parameter("galvo_defl_zeta", "galvanometer.deflection.damping_ratio", 0.64, 0.54, 0.74, "uniform", "-", 1.0,
              "as the load galvanometer; independent of it, so the two channels mismatch"),
    Parameter("galvo_delay_correction", "reduction.galvanometer_delay", 1.0, 0.0, 1.0, "switch", "", 1.0,
              "reduction option: the channel mismatch (skew 2ζ_D/ω_D − 2ζ_L/ω_L) left in (nominal, 'ignore') or "
              "removed ('correct')", "corrected", "ignored"),
    Parameter("paper_speed", "visicorder.paper_speed", 1.0 * INCH, 0.5 * INCH, 2.5 * INCH, "setting", "in/s", INCH,
              "rig file 1 in/s (assumed); the neighbouring steps of the speed switch. The reader reads every 0.01 in "
              "along the paper (the 0.01-s timing lines at 1 in/s), so the speed sets the time between readings"),
    Parameter("reading_resolution", "reader.resolution", 0.01 * INCH, 0.005 * INCH, 0.02 * INCH, "setting", "in", INCH,
              "issue 3: traces read to 0.01 in; 0.005 in (a magnifier) and 0.02 in (a coarse scale)"),
    Parameter("reader_noise", "reader.error_sigma", 0.003 * INCH, 0.0, 0.006 * INCH, "uniform", "in", INCH,
              "rig file 0.003 in (assumed: a third of the resolution); 0 to twice that"),
    Parameter("bridge_nonlinearity", "fidelity.load_cell", 1.0, 0.0, 1.0, "switch", "", 1.0,
              "load-cell full bridge with Poisson arms is non-linear, k(1 − ν)/(2 + 4R_L/R) (Hoffmann 1989); "
              "alternative: a linear bridge of the same sensitivity", "linear bridge", "exact bridge"),
    Parameter("excitation_regulation_load", "balance.load.regulation_error", 0.002, 0.0, 0.004, "uniform", "%", 0.01,
              "rig file 0.2 % (assumed transistor-regulated supply); the unit's actual error unknown within ±0.2 %"),
    Parameter("excitation_regulation_defl", "balance.deflection.regulation_error", 0.002, 0.0, 0.004, "uniform", "%",
              0.01, "as the load unit, independent of it"),
    Parameter("excitation_drift", "balance.load.drift_rms+balance.deflection.drift_rms", 0.0005, 0.0, 0.001, "uniform",
              "%", 0.01, "rig file 0.05 % rms over 1800 s (assumed warm-up drift); 0 to twice that"),
    Parameter("lead_resistance_load", "load_cell.lead_resistance", 0.5, 0.0, 1.0, "uniform", "ohm", 1.0,
              "rig file 0.5 Ω (~10 ft of 22 AWG per lead, assumed); 0–20 ft; the data sheet assumes 0.5 Ω"),
    Parameter("lead_resistance_defl", "deflection.lead_resistance", 0.5, 0.0, 1.0, "uniform", "ohm", 1.0,
              "as the load cell"),
    Parameter("frame_compliance", "cell.frame_compliance", 1.0e-8, 0.9e-8, 1.1e-8, "uniform", "m/N", 1.0,
              "rig file 1e-8 m/N (assumed); the reduction applies the nominal static calibration (the concrete "
              "cylinder of Ch V), the actual compliance is assumed within ±10 % of it (calibration repeatability)"),
    Parameter("bedding_compliance", "cell.bedding_compliance", 2.0e-9, 0.0, 4.0e-9, "uniform", "m/N", 1.0,
              "rig file 2e-9 m/N, τ = 20 ms (assumed): the rate-dependent (dynamic) compliance a static "
              "calibration misses (Ch V: 'this static deformation may not be the same as that induced by dynamic "
              "loads'); 0 to twice"),
    Parameter("compliance_correction", "reduction.compliance", 1.0, 0.0, 1.0, "switch", "", 1.0,
              "reduction option: the static cell calibration applied (nominal) or not (uncorrected compliance)",
              "uncorrected", "static law"),
    Parameter("piston_friction", "cell.friction_force", 0.45 * LBF, 0.0, 0.9 * LBF, "uniform", "lbf", LBF,
              "rig file 0.45 lbf (two linear ball bushings, Ch IV; assumed); 0 to twice; the data sheet holds 0.45 lbf"),
    Parameter("piston_diameter", "cell.piston_diameter", 1.0 * INCH, 0.99 * INCH, 1.01 * INCH, "uniform", "in", INCH,
              "Ch IV: 1-in piston; effective area of the seal assumed within ±2 % (the cell pressure on the "
              "piston, σ3 A_p, is corrected with the nominal area)"),
    Parameter("uplift_correction", "reduction.cell.piston_area", 1.0, 0.0, 1.0, "switch", "", 1.0,
              "reduction option: the cell pressure on the piston (σ3 A_p = 7.9 lbf at 10 psi) corrected "
              "(nominal) or ignored", "ignored", "corrected"),
    Parameter("burette_resolution", "burette.resolution", 0.1 * CM3, 0.05 * CM3, 0.2 * CM3, "setting", "cm3", CM3,
              "rig file 0.1 cm³ graduation (assumed, Fig 4.5); a 0.05 or 0.2 cm³ burette"),
)
BY_NAME = {p.name: p for p in PARAMETERS}
KINDS = ("uniform", "setting", "switch")


def select_parameters(names=None) -> tuple[Parameter, ...]:
    """The parameters by name (None: all); unknown names are an InputError."""
    if names is None:
        return PARAMETERS
    names = list(names)
    if not names:
        raise InputError("parameters", "[]", "at least one parameter (an empty sweep has no result)")
    out = []
    for n in names:
        if n not in BY_NAME:
            raise InputError("parameters", n, "one of " + ", ".join(BY_NAME))
        out.append(BY_NAME[n])
    return tuple(out)


# =========================================================================== the base response
@dataclass
class Base:
    """The specimen response of the scene, captured once: the loading chain's history of the
    recorded cycle, and what the nominal rig made of it."""

    spec: Any               # rig.rigfile.RigSpec of the nominal rig
    seed: int
    history: Any            # rig.history.LoadHistory of the recorded cycle
    channels: dict          # the data sheet (records.Channel) of the nominal rig
    metadata: dict          # Start.metadata: the rig's operator data sheet (Rig.operator_sheet)
    specimen: Any           # records.Specimen
    cycle: Any              # the rig's own CycleRecord (validation)
    reading: Any            # the rig's own Reading
    truth: Any              # the rig's own TruthCycle
    true_modulus: float = math.nan
    bedding_unit: np.ndarray | None = None   # bedding lag per unit C_b at the nominal τ_b [m per m/N]

    @property
    def repetition(self) -> int:
        return self.history.repetition

    def decimated(self, k: int) -> "Base":
        """The history at every k-th internal sample (the instrument chain at rate/k; k = 1: this base)."""
        if k == 1:
            return self
        return dataclasses.replace(self, history=self.history.decimated(k),
                                   bedding_unit=np.ascontiguousarray(self.bedding_unit[::k]))


def capture_base(spec_text: str | None = None, seed: int | None = None) -> Base:
    """Run the scene on the full rig up to its recorded cycle; keep that cycle's load history."""
    from ..rig.rig import Rig
    from ..rig.rigfile import parse_rig_text
    from ..specimen.factory import make_specimen

    text = spec_text if spec_text is not None else RIG_FILE.read_text(encoding="utf-8")
    spec = parse_rig_text(text, str(RIG_FILE))
    sp = SCENE["specimen"]
    model = make_specimen(array=sp["array"], formulation=sp["formulation"], modulus=sp["E [Pa]"], poisson=sp["nu"],
                          friction=sp["f"], radius=sp["r [m]"])
    seed = SCENE["base seed"] if seed is None else int(seed)
    rig = Rig(spec, model, SCENE["sigma3 [Pa]"], seed=seed)
    if rig.advance(SCENE["deviator [Pa]"], SCENE["shakedown cycles"]) != SCENE["shakedown cycles"]:
        raise InputError("scene", "shakedown", "a specimen that carries the scene's deviator")
    history = rig.load_cycle(SCENE["deviator [Pa]"])
    if history.failed:
        raise InputError("scene", "failed", "a specimen that carries the scene's deviator")
    own = rig.measurement.measure(history, seed)  # the rig's own recorded cycle
    base = Base(spec, seed, history, dict(rig.channels), rig.operator_sheet(rig.sigma3).to_metadata(),
                rig.specimen_block(), own.cycle, own.reading, own.truth)
    q = history.deviator_force / history.area
    base.true_modulus = true_values(history.t, q, history.eps1, history.pulse_on, history.pulse_off)[
        "resilient modulus [Pa]"]
    base.bedding_unit = bedding_lag(history.t, history.deviator_force, spec.params["cell"].bedding_time)
    return base


def bedding_lag(t, force, tau):
    """δ_b − C_b F of the cell's Kelvin–Voigt bedding per unit C_b [m per (m/N)] for the force
    history [N] at the times t [s], with retardation time ``tau`` [s]: the bedding part of
    ``TriaxialCell.compliance_history``, taken from the hardware module (a cell whose compliance
    is all bedding, C_f = C_b = 1e-6 m/N, no seating)."""
    from ..hardware.triaxial_cell import TriaxialCell, TriaxialCellParams

    unit = 1e-6
    cell = TriaxialCell(TriaxialCellParams(frame_compliance=unit, bedding_compliance=unit, bedding_time=tau,
                                           seating_deflection=0.0))
    return (np.asarray(cell.compliance_history(t, force), float) - unit * np.asarray(force, float)) / unit


def true_values(t, q, eps, on, off, settle=0.05) -> dict:
    """True per-cycle quantities on the definitions of docs/reduction.md: rest before the cam
    closes, rest from ``settle`` after the force is back (q [Pa], ε [-] at the times t)."""
    before = t < on
    F_back = np.flatnonzero((t > off) & (q <= q[before].max() + 1e-9 * max(q.max(), 1.0)))
    i_end = int(F_back[0]) if F_back.size else t.size - 1
    after = t >= t[i_end] + settle
    q_rest = float(np.median(q[before]))
    q_peak = float(np.max(q))
    e0 = float(np.median(eps[before]))
    e = eps - e0
    e_peak = float(np.max(e[~after]))
    e_after = float(np.median(e[after]))
    e_r = e_peak - e_after
    return {"deviator cyclic [Pa]": q_peak - q_rest, "resilient strain [-]": e_r, "strain peak [-]": e_peak,
            "resilient modulus [Pa]": (q_peak - q_rest) / e_r, "deviator rest [Pa]": q_rest, "_e": e, "_q": q}


def loading_branch(q, e):
    """The loading branch (foot to peak) of a pulse: q made monotone by its running maximum."""
    i_pk = int(np.argmax(q))
    before = np.flatnonzero(q[:i_pk + 1] <= q[0] + 1e-9 * abs(q[i_pk]))
    foot = int(before[-1]) if before.size else 0
    qb = np.maximum.accumulate(q[foot:i_pk + 1])
    return qb, e[foot:i_pk + 1]


def secant_ratio(q, e, q_rest):
    """M_sec(50 %) / M_sec(100 %) of a loading branch (ε from rest, q from its rest)."""
    qc = q - q_rest
    peak = qc[-1]
    if not (peak > 0) or qc.size < 2:
        return math.nan
    qu, first = np.unique(qc, return_index=True)
    e50 = float(np.interp(0.5 * peak, qu, e[first]))
    return (0.5 * peak / e50) / (peak / e[-1]) if e50 > 0 and e[-1] > 0 else math.nan


# =========================================================================== one sample
def sample_spec(spec, names: tuple, values):
    """The rig spec of one sample (its values set by ``RigSpec.replace``, a paper speed read at
    the nominal places along the paper, a fidelity switch at its version) and the reduction
    switches (name -> value)."""
    switches = {}
    changes = {}
    for name, val in zip(names, values):
        p = BY_NAME[name]
        if p.kind == "switch":
            switches[name] = float(val)
            if p.key.startswith("fidelity."):
                changes[p.key] = SWITCH_VERSIONS[name][float(val)]
            continue
        for key in p.key.split("+"):
            table, field_ = key.rsplit(".", 1)
            if getattr(spec.params[table], field_) != float(val):
                changes[key] = float(val)
    vis = spec.params["visicorder"]
    if changes.get("visicorder.paper_speed", vis.paper_speed) != vis.paper_speed:
        # the reader reads every 0.01 in along the paper: the timing lines at the nominal speed
        changes["reader.pitch"] = vis.paper_speed * vis.timing_line_interval
    out = spec.replace_values(changes, source="instrument-error sample") if changes else spec
    return out, switches


def sample_history(base: Base, cell):
    """The base history under the cell ``cell`` (TriaxialCellParams) instead of the nominal one
    (module docstring, "Approximation"): the force change of friction, uplift and weight exact
    (from the captured ram force and velocity), the specimen's strain moved by its secant
    compliance, the cell deflection by the static law at the new force plus the bedding lag."""
    from ..hardware.triaxial_cell import TriaxialCell

    h = base.history
    nominal = base.spec.params["cell"]
    if cell == nominal:
        return h
    cell_s, cell_n = TriaxialCell(cell), TriaxialCell(nominal)
    s3 = float(h.sigma3[0])
    v = h.head_velocity
    F_dev = h.deviator_force
    dF_raw = (cell_s.friction(v, s3) - cell_n.friction(v, s3) - (cell_s.uplift(s3) - cell_n.uplift(s3))
              + (cell.piston_head_weight - nominal.piston_head_weight))
    if np.any(dF_raw != 0.0):
        F_dev = np.maximum(cell_n.force_on_specimen(h.ram_force, s3, v) + dF_raw, 0.0)
    area0 = math.pi * nominal.specimen_diameter**2 / 4.0
    d_eps = (F_dev - h.deviator_force) / (area0 * base.true_modulus)  # the specimen's secant compliance
    eps1 = h.eps1 + d_eps
    u_s = (eps1 - eps1[0]) * nominal.specimen_height
    lag = base.bedding_unit if cell.bedding_time == nominal.bedding_time else \
        bedding_lag(h.t, h.deviator_force, cell.bedding_time)
    u_c = np.asarray(cell_s.static_deflection(F_dev), float) + cell.bedding_compliance * lag
    u_c = u_c - u_c[0]
    e1, e3 = h.strain_after
    return h.with_arrays(deviator_force=F_dev, eps1=eps1, sigma1=s3 + F_dev / h.area, cell_deflection=u_c,
                         head_movement=u_s + u_c, strain_after=(e1 + float(d_eps[-1]), e3))


def sample_cycle(base: Base, spec, seed: int, branches: dict | None = None):
    """One sample: the rig's measurement chain of ``spec`` on the base history (under the sample's
    cell).  Returns (CycleRecord, Reading, true quantities with the loading-branch arrays)."""
    from ..rig.measurement import MeasurementChain

    h = sample_history(base, spec.params["cell"])
    out = MeasurementChain.from_spec(spec).measure(h, int(seed))
    t = h.t
    idx = MeasurementChain.sample_index(h, out.cycle.time)
    q_full = h.deviator_force / h.area
    tv = true_values(t[idx], q_full[idx], h.eps1[idx], h.pulse_on, h.pulse_off)
    cached = branches is not None and h is base.history and "base" in branches
    if cached:
        qb, eb, R = branches["base"]
    else:  # the loading branch at the internal rate (before the cam opens)
        before = t < h.pulse_on
        upto = t < h.pulse_off
        q_rest = float(np.median(q_full[before]))
        e = h.eps1[upto] - float(np.median(h.eps1[before]))
        qb, eb = loading_branch(q_full[upto], e)
        R = secant_ratio(qb, eb, q_rest)
        if branches is not None and h is base.history:
            branches["base"] = (qb, eb, R)
    tv["branch q"], tv["branch e"], tv["secant ratio"] = qb, eb, R
    return out.cycle, out.reading, tv


# =========================================================================== a batch of samples
def reduction_config(switches: dict, metadata: dict):
    """The operator's reduction with the switches applied (None: the record's own sheet)."""
    from ..records import CellCalibration, CellCompliance, OperatorSheet
    from ..reduction import ReductionConfig

    kw = {}
    if switches.get("compliance_correction", 1.0) == 0.0:
        kw["compliance"] = CellCompliance.none()
    if switches.get("uplift_correction", 1.0) == 0.0:
        c = OperatorSheet.from_metadata(metadata).cell
        kw["cell"] = CellCalibration(piston_area=0.0, head_weight=c.head_weight, friction=c.friction,
                                     friction_per_pressure=c.friction_per_pressure, source="uplift ignored")
    if switches.get("galvo_delay_correction", 1.0) == 0.0:
        kw["galvanometer_delay"] = "correct"
    return ReductionConfig(**kw) if kw else None


def samples_task(base: Base, names: tuple, X: np.ndarray, seeds: np.ndarray, decimate: int = 1) -> dict:
    """Run and reduce a batch of samples (rows of X: values of ``names``; one seed each).
    All samples of a batch share the switch values of their first row (the reduction config)."""
    from ..records import Record, Start, Stop
    from ..reduction import reduce_record

    base = base.decimated(int(decimate))
    X = np.asarray(X, float)
    n = X.shape[0]
    cycles, readings, truths = [], [], []
    branches: dict = {}
    switches0 = None
    for i in range(n):
        spec, switches = sample_spec(base.spec, names, X[i])
        if switches0 is None:
            switches0 = switches
        elif switches != switches0:
            raise InputError("batch", "mixed switches", "one reduction configuration per batch")
        cyc, rd, tv = sample_cycle(base, spec, int(seeds[i]), branches)
        # each sample is its own cycle: repetition i + 1, its own reading
        cycles.append(dataclasses.replace(cyc, repetition=i + 1))
        readings.append(dataclasses.replace(rd, repetition=i + 1))
        truths.append(tv)
    rec = Record(Start(source="synthetic", rig_text=base.spec.text, metadata=base.metadata, specimen=base.specimen),
                 base.channels, cycles, readings, [], Stop("success"))
    red = reduce_record(rec, reduction_config(switches0 or {}, base.metadata))
    cyc_df = red.cycles
    cur = red.curves
    cyc_idx = cur["cycle"].to_numpy()
    bounds = np.searchsorted(cyc_idx, np.arange(n + 1))
    q_all = cur["deviator [Pa]"].to_numpy(float)
    e_all = cur["axial strain [-]"].to_numpy(float)
    out = {k: np.full(n, np.nan) for k in ("modulus", "true modulus", "modulus error", "secant ratio",
                                           "true secant ratio", "shape error", "curve rms error")}
    out["flags"] = np.zeros(n, np.int64)
    M = cyc_df["resilient modulus [Pa]"].to_numpy(float)
    q_rest = cyc_df["deviator rest [Pa]"].to_numpy(float)
    reduced = cyc_df["reduced"].to_numpy(bool)
    nflags = cyc_df["flags"].map(len).to_numpy()
    for i in range(n):
        tv = truths[i]
        out["true modulus"][i] = tv["resilient modulus [Pa]"]
        out["true secant ratio"][i] = tv["secant ratio"]
        out["flags"][i] = nflags[i]
        if not reduced[i]:
            continue
        out["modulus"][i] = M[i]
        out["modulus error"][i] = M[i] / tv["resilient modulus [Pa]"] - 1.0
        q, e = q_all[bounds[i]:bounds[i + 1]], e_all[bounds[i]:bounds[i + 1]]
        if q.size >= 2:
            R = secant_ratio(np.maximum.accumulate(q), e, q_rest[i])
            out["secant ratio"][i] = R
            out["shape error"][i] = R / tv["secant ratio"] - 1.0
            qb, first = np.unique(tv["branch q"], return_index=True)
            e_true = np.interp(q, qb, tv["branch e"][first])
            out["curve rms error"][i] = float(np.sqrt(np.mean((e - e_true) ** 2)) / tv["branch e"][-1])
    return out


# =========================================================================== BLAS threads
_BLAS_SYMBOLS = (("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
                 ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
                 ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
                 ("openblas_set_num_threads", "openblas_get_num_threads"))


class single_thread_blas:
    """Context manager: the OpenBLAS libraries loaded in this process run on one thread.

    The tasks call small LAPACK routines (the 4x4 matrix exponential of each galvanometer's
    discretisation, the Radau solver's LU); with OpenBLAS's thread pool on a machine whose cores
    are busy (two worker processes on two cores) each call waits milliseconds for the pool.
    Found through /proc/self/maps (Linux); elsewhere, or if a library does not export the
    symbols, nothing changes.  The previous thread counts are restored on exit."""

    def __enter__(self):
        import ctypes

        self._restore = []
        try:
            with open("/proc/self/maps", encoding="utf-8") as f:
                paths = sorted({ln.split()[-1] for ln in f if "openblas" in ln.lower() and ".so" in ln})
        except OSError:
            paths = []
        for path in paths:
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for set_name, get_name in _BLAS_SYMBOLS:
                if hasattr(lib, set_name) and hasattr(lib, get_name):
                    get, set_ = getattr(lib, get_name), getattr(lib, set_name)
                    get.restype = ctypes.c_int
                    set_.argtypes = [ctypes.c_int]
                    self._restore.append((set_, int(get())))
                    set_(1)
                    break
        return self

    def __exit__(self, *exc):
        for set_, n in self._restore:
            set_(n)
        return False


def batch_task(base: Base, names: tuple, X: np.ndarray, seeds: np.ndarray, decimate: int = 1) -> dict:
    """A task of the study: :func:`samples_task` with single-threaded BLAS."""
    with single_thread_blas():
        return samples_task(base, names, X, seeds, decimate)


# =========================================================================== sampling and budget
def _draws(params, n, replicates, seed):
    rng = np.random.default_rng(seed)
    oat_seeds = rng.integers(0, 2**63 - 1, size=replicates, dtype=np.int64)
    lo = np.array([p.low if p.kind == "uniform" else p.nominal for p in params], float)
    hi = np.array([p.high if p.kind == "uniform" else p.nominal for p in params], float)
    X = np.empty((n, len(params)))
    seeds = np.empty(n, np.int64)
    for i in range(n):
        X[i] = rng.uniform(lo, hi)
        seeds[i] = rng.integers(0, 2**63 - 1, dtype=np.int64)
    return oat_seeds, X, seeds


def first_order_shares(X: np.ndarray, y: np.ndarray, bins: int | None = None) -> np.ndarray:
    """First-order variance shares S_j = Var(E[y | x_j]) / Var(y) from a sample, by the conditional
    means in k equal-count bins of each x_j, less the bias of the binned estimator (the spread of
    k bin means of pure noise: (k − 1)/(n − k) times the pooled within-bin variance); NaN samples
    are left out, a constant x_j has 0."""
    ok = np.isfinite(y)
    X, y = X[ok], y[ok]
    n = y.size
    out = np.zeros(X.shape[1])
    var = float(np.var(y))
    if n < 4 or var == 0.0:
        return out
    k = bins or max(2, min(50, int(math.sqrt(n) / 2)))
    for j in range(X.shape[1]):
        x = X[:, j]
        if np.ptp(x) == 0.0:
            continue
        order = np.argsort(x, kind="stable")
        groups = np.array_split(y[order], k)
        means = np.array([g.mean() for g in groups])
        sizes = np.array([g.size for g in groups], float)
        between = float(np.sum(sizes * (means - y.mean()) ** 2) / n)
        within = float(sum(np.sum((g - g.mean()) ** 2) for g in groups) / max(n - k, 1))
        out[j] = (between - (k - 1) / n * within) / var
    return out


def _chunks(n, size):
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def run(out_dir, executor="processes", scheduler=None, workers=None, quiet=True, samples=1000, seed=0,
        parameters=None, replicates=10, batch=250, base_seed=None, decimate=1):
    """Run the study; returns the file names written (see the module docstring).

    samples    : Monte Carlo samples (>= 1)        seed       : seed of the sampling (>= 0)
    parameters : names of the error sources (None: all of :data:`PARAMETERS`)
    replicates : common-random-number seeds of the one-at-a-time runs (>= 1)
    batch      : samples per task (the executors get few, large tasks)
    base_seed  : seed of the rig run that gives the specimen response (default SCENE["base seed"])
    decimate   : run the instrument chain on every k-th internal sample (1: the rig's own rate;
                 docs/studies.md gives the measured effect of 2 and 4)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    for name, v, lo in (("--samples", samples, 1), ("replicates", replicates, 1), ("batch", batch, 1),
                        ("decimate", decimate, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise InputError(name, v, f"an integer >= {lo}" + (" (an empty sweep has no result)" if lo == 1 else ""))
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("--seed", seed, "an integer >= 0")
    params = select_parameters(parameters)
    names = tuple(p.name for p in params)
    t_start = time.perf_counter()
    with single_thread_blas():
        base = capture_base(seed=base_seed)
    t_base = time.perf_counter() - t_start
    oat_seeds, X, seeds = _draws(params, int(samples), int(replicates), int(seed))
    nominal = np.array([p.nominal for p in params], float)
    # ------------------------------------------------------------ tasks: OAT (grouped by switch), MC
    oat_rows = [("nominal", "", nominal)]
    for j, p in enumerate(params):
        levels = [("low", p.low)] if p.kind == "switch" else [("low", p.low), ("high", p.high)]
        for lab, v in levels:
            x = nominal.copy()
            x[j] = v
            oat_rows.append((p.name, lab, x))
    groups: dict[tuple, list[int]] = {}
    for k, (_, _, x) in enumerate(oat_rows):
        key = tuple(float(x[j]) for j, p in enumerate(params) if p.kind == "switch")
        groups.setdefault(key, []).append(k)
    tasks, kinds = [], []
    R = len(oat_seeds)
    for gi, (key, ks) in enumerate(groups.items()):
        rows = np.repeat(np.array([oat_rows[k][2] for k in ks]), R, axis=0)
        sd = np.tile(oat_seeds, len(ks))
        for a, b in _chunks(rows.shape[0], batch):
            tasks.append((base, names, rows[a:b], sd[a:b], int(decimate)))
            kinds.append(("oat", gi, a, b))
    for a, b in _chunks(X.shape[0], batch):
        tasks.append((base, names, X[a:b], seeds[a:b], int(decimate)))
        kinds.append(("mc", None, a, b))
    t0 = time.perf_counter()
    results = run_tasks(batch_task, tasks, executor=executor, scheduler=scheduler, workers=workers,
                        desc="instrument-error", quiet=quiet)
    t_tasks = time.perf_counter() - t0
    # ------------------------------------------------------------ gather (results come in task order)
    keys = ("modulus", "true modulus", "modulus error", "secant ratio", "true secant ratio", "shape error",
            "curve rms error", "flags")
    mc = {k: np.full(X.shape[0], np.nan) for k in keys}
    flat = {gi: {k: np.full(len(ks) * R, np.nan) for k in keys} for gi, ks in enumerate(groups.values())}
    for (kind, gi, a, b), res in zip(kinds, results):
        dest = mc if kind == "mc" else flat[gi]
        for k in keys:
            dest[k][a:b] = res[k]
    oat_out = {k: np.full((len(oat_rows), R), np.nan) for k in keys}
    for gi, ks in enumerate(groups.values()):
        for k in keys:
            oat_out[k][ks, :] = flat[gi][k].reshape(len(ks), R)
    return _write(out_dir, params, base, oat_rows, oat_out, X, seeds, mc, R, int(seed), t_base, t_tasks,
                  t_start, plt, pd, executor, int(decimate))


# =========================================================================== output
def _fmt(v, digits=4):
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{digits}g}"


def _md(df, digits=4) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.itertuples(index=False, name=None):
        lines.append("| " + " | ".join(_fmt(v, digits) for v in row) + " |")
    return "\n".join(lines)


def _shown(p: Parameter, v: float, which: str = "") -> str:
    if p.kind == "switch":
        return p.low_label if which == "low" else p.high_label
    return f"{p.shown(v):.4g}"


def parameters_frame(params):
    import pandas as pd

    rows = []
    for p in params:
        dist = {"uniform": f"uniform [{_shown(p, p.low)}, {_shown(p, p.high)}] {p.unit}",
                "setting": "setting: one-at-a-time only", "switch": "switch: one-at-a-time only"}[p.kind]
        rows.append({"parameter": p.name, "rig-file key": p.key, "nominal": _shown(p, p.nominal, "high"),
                     "low": _shown(p, p.low, "low"), "high": _shown(p, p.high, "high"), "unit": p.unit,
                     "Monte Carlo": dist, "source / assumption": p.source})
    return pd.DataFrame(rows)


def _write(out_dir, params, base, oat_rows, oat_out, X, seeds, mc, R, seed, t_base, t_tasks, t_start, plt, pd,
           executor, decimate=1):
    names = [p.name for p in params]
    me, se, ce = oat_out["modulus error"], oat_out["shape error"], oat_out["curve rms error"]
    nom = {"modulus": me[0], "shape": se[0], "curve": ce[0]}
    # ---------------------------------------------------------------- OAT table
    oat_tab = []
    change = {}
    for k, (name, level, x) in enumerate(oat_rows):
        p = BY_NAME.get(name)
        d_m = np.nanmean(me[k] - nom["modulus"]) if k else 0.0
        d_s = np.nanmean(se[k] - nom["shape"]) if k else 0.0
        d_c = np.nanmean(ce[k] - nom["curve"]) if k else 0.0
        change[(name, level)] = (d_m, d_s, d_c)
        oat_tab.append({"parameter": name, "level": level or "nominal",
                        "value": _shown(p, x[names.index(name)], level) if p else "",
                        "unit": p.unit if p else "",
                        "modulus error [%]": 100 * np.nanmean(me[k]), "shape error [%]": 100 * np.nanmean(se[k]),
                        "curve rms error [%]": 100 * np.nanmean(ce[k]),
                        "modulus change [%]": 100 * d_m, "shape change [%]": 100 * d_s, "curve rms change [%]": 100 * d_c,
                        "modulus change sd [%]": 100 * float(np.nanstd(me[k] - nom["modulus"])) if k else 0.0,
                        "replicates": int(np.isfinite(me[k]).sum()),
                        "flagged": int(np.nansum(oat_out["flags"][k]))})
    oat_df = pd.DataFrame(oat_tab)
    # ---------------------------------------------------------------- MC shares
    sampled = [j for j, p in enumerate(params) if p.kind == "uniform"]
    share_m = first_order_shares(X[:, sampled], mc["modulus error"]) if sampled else np.zeros(0)
    share_s = first_order_shares(X[:, sampled], mc["shape error"]) if sampled else np.zeros(0)
    share = {params[j].name: (share_m[i], share_s[i]) for i, j in enumerate(sampled)}
    budget = []
    for p in params:
        lo = change.get((p.name, "low"), (math.nan,) * 3)
        hi = change.get((p.name, "high"), (math.nan,) * 3)
        sm, ss = share.get(p.name, (math.nan, math.nan))
        budget.append({"parameter": p.name, "low": _shown(p, p.low, "low"), "high": _shown(p, p.high, "high"),
                       "unit": p.unit, "Mr change low [%]": 100 * lo[0], "Mr change high [%]": 100 * hi[0],
                       "shape change low [%]": 100 * lo[1], "shape change high [%]": 100 * hi[1],
                       "MC variance share Mr [%]": 100 * sm, "MC variance share shape [%]": 100 * ss})
    if sampled:
        budget.append({"parameter": "residual (random draws, interactions)", "low": "", "high": "", "unit": "",
                       "Mr change low [%]": math.nan, "Mr change high [%]": math.nan,
                       "shape change low [%]": math.nan, "shape change high [%]": math.nan,
                       "MC variance share Mr [%]": 100 * (1 - float(np.sum(share_m))),
                       "MC variance share shape [%]": 100 * (1 - float(np.sum(share_s)))})
    budget_df = pd.DataFrame(budget)
    # ---------------------------------------------------------------- MC samples
    mc_df = pd.DataFrame({"sample": np.arange(X.shape[0]), "seed": seeds})
    for j, p in enumerate(params):
        if p.kind == "uniform":
            mc_df[f"{p.name} [{p.unit}]"] = X[:, j] / p.scale
    mc_df["reduced modulus [Pa]"] = mc["modulus"]
    mc_df["true modulus [Pa]"] = mc["true modulus"]
    mc_df["modulus error [-]"] = mc["modulus error"]
    mc_df["secant ratio M50/M100 [-]"] = mc["secant ratio"]
    mc_df["true secant ratio [-]"] = mc["true secant ratio"]
    mc_df["shape error [-]"] = mc["shape error"]
    mc_df["curve rms strain error [-]"] = mc["curve rms error"]
    mc_df["flags"] = mc["flags"].astype(np.int64)
    em = mc["modulus error"][np.isfinite(mc["modulus error"])]
    es = mc["shape error"][np.isfinite(mc["shape error"])]
    ec = mc["curve rms error"][np.isfinite(mc["curve rms error"])]

    def stats(v):
        if v.size == 0:
            return {"mean": math.nan, "sd": math.nan, "p2.5": math.nan, "p97.5": math.nan}
        return {"mean": float(v.mean()), "sd": float(v.std()), "p2.5": float(np.percentile(v, 2.5)),
                "p97.5": float(np.percentile(v, 97.5))}

    st = {"modulus error": stats(em), "shape error": stats(es), "curve rms error": stats(ec)}
    with StudyOutput(out_dir) as out:
        pt = parameters_frame(params)
        out.write_csv("parameters.csv", pt)
        out.write_text("parameters.md", "# Error sources of the instrument-error study\n\n" + _md(pt) + "\n")
        out.write_csv("oat.csv", oat_df)
        out.write_csv("error_budget.csv", budget_df)
        out.write_text("error_budget.md", "# Error budget: reduced resilient modulus and curve shape\n\n"
                       "Changes are in percentage points of the error against the truth of the same sample, "
                       f"mean of {R} common-random-number replicates; shares are first-order variance shares of the "
                       f"{X.shape[0]}-sample Monte Carlo.\n\n" + _md(budget_df, 3) + "\n")
        out.write_csv("mc_samples.csv", mc_df)
        # tornado
        fig, axes = plt.subplots(1, 2, figsize=(12, 0.35 * len(params) + 2), sharey=True)
        order = sorted(range(len(params)), key=lambda i: np.nanmax(np.abs([budget[i]["Mr change low [%]"],
                                                                          budget[i]["Mr change high [%]"], 0.0])))
        for ax, (lo_k, hi_k, title) in zip(axes, (("Mr change low [%]", "Mr change high [%]", "resilient modulus"),
                                                  ("shape change low [%]", "shape change high [%]",
                                                   "curve shape M50/M100"))):
            ys = np.arange(len(order))
            lo_v = [np.nan_to_num(budget[i][lo_k]) for i in order]
            hi_v = [np.nan_to_num(budget[i][hi_k]) for i in order]
            ax.barh(ys, lo_v, color="tab:blue", label="low")
            ax.barh(ys, hi_v, color="tab:orange", alpha=0.8, label="high")
            ax.axvline(0.0, color="k", lw=0.8)
            ax.set_yticks(ys)
            ax.set_yticklabels([params[i].name for i in order], fontsize=8)
            ax.set_xlabel("change of the error against the truth [percentage points]")
            ax.set_title(title)
            ax.legend(fontsize=8)
        fig.suptitle(f"one-at-a-time sensitivities ({R} replicates), tti-1966 rig, 30-psi pulse at σ3 = 10 psi")
        fig.tight_layout()
        out.savefig("tornado.png", fig)
        plt.close(fig)
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for ax, v, lab in ((axes[0], em, "resilient modulus error M_r,red/M_r,true − 1 [%]"),
                           (axes[1], es, "shape error R_red/R_true − 1 [%]")):
            if v.size:
                ax.hist(100 * v, bins=max(5, min(80, int(math.sqrt(v.size)))), color="tab:gray")
                ax.axvline(100 * v.mean(), color="tab:red", label=f"mean {100 * v.mean():.3g} %")
                ax.legend(fontsize=8)
            ax.set_xlabel(lab)
            ax.set_ylabel("samples")
        fig.suptitle(f"Monte Carlo, {X.shape[0]} samples (seed {seed})")
        fig.tight_layout()
        out.savefig("mc_histogram.png", fig)
        plt.close(fig)
        top = sorted(share.items(), key=lambda kv: -kv[1][0])[:5]
        lines = [
            "# Instrument-error study (tti-1966 rig)", "",
            f"Scene: {SCENE['specimen']['array']} specimen (E = 10e6 psi, ν = 0.2, f = 0.5), σ3 = "
            f"{SCENE['sigma3 [Pa]'] / PSI:g} psi, {SCENE['deviator [Pa]'] / PSI:g}-psi square pulse recorded at "
            f"repetition {base.repetition} (after {SCENE['shakedown cycles']} shakedown cycles); true resilient "
            f"modulus {base.true_modulus / 1e6:.1f} MPa ({base.true_modulus / PSI / 1e3:.1f} ksi).", "",
            "## Result", "",
            f"* Nominal rig (every parameter at its rig-file value, {R} replicate seeds): resilient modulus error "
            f"{100 * np.nanmean(me[0]):+.3f} % (sd {100 * np.nanstd(me[0]):.3f} %), curve shape error "
            f"{100 * np.nanmean(se[0]):+.2f} %, RMS strain error along the loading branch "
            f"{100 * np.nanmean(ce[0]):.2f} % of the peak strain.",
            f"* Monte Carlo ({X.shape[0]} samples, seed {seed}): modulus error mean {100 * st['modulus error']['mean']:+.3f} %, "
            f"sd {100 * st['modulus error']['sd']:.3f} %, 95 % within [{100 * st['modulus error']['p2.5']:+.3f}, "
            f"{100 * st['modulus error']['p97.5']:+.3f}] %; shape error mean {100 * st['shape error']['mean']:+.2f} %, "
            f"sd {100 * st['shape error']['sd']:.2f} %; {int(np.sum(mc['flags'] > 0))} samples with flags, "
            f"{int(np.sum(~np.isfinite(mc['modulus error'])))} not reduced.",
            "* Largest first-order shares of the modulus variance: "
            + (", ".join(f"{k} {100 * v[0]:.1f} %" for k, v in top) if top else "none sampled") + ".", "",
            "## Error budget", "", _md(budget_df, 3), "",
            "Changes: percentage points of the error against the truth of the same sample, from the nominal, mean of "
            f"the {R} common-random-number replicates (the same reader, drift and burette draws at low, nominal and "
            "high). Settings and switches are one-at-a-time only. Shares: Var(E[y|x_i])/Var(y) in equal-count bins; "
            "the residual holds the random draws (reader error, drift, burette) and the interactions; small "
            "negative shares are zero within the estimator's noise. The modulus histogram is a comb: the resilient "
            "strain is read in whole 0.01-in steps (~0.3 % of the deflection excursion).", "",
            "## Method and approximations", "",
            "The loading chain (timer, valve, hydraulics, cell, specimen) runs once (`Rig.load_cycle`); its "
            "load history (the rig's seam, at the internal rate) goes through the rig's own measurement chain "
            "(`MeasurementChain`: bridges, balance units, galvanometers, paper, reader, burette) built for each "
            "sample from the rig file with the sample's values (`RigSpec.replace_values`), and is reduced by "
            "`reduce_record` with the operator's nominal data sheet (`Rig.operator_sheet`). At the nominal parameters "
            "the sample is the rig's own recorded cycle (bit for bit, the excitation drift included).",
            "",
            "* Friction and the piston area change the force on the specimen by ΔF (exact, from the captured ram "
            "force and velocity); the specimen's strain moves by ΔF/(A0 M_true) (its secant compliance, not a new "
            "lattice solve) and the cell deflection follows the static law at the new force plus the nominal bedding "
            "lag: second order in the modulus error.",
            "* The excitation drift is the rig's: drawn on a fixed 0.01-s grid from each balance unit's stream and "
            "interpolated linearly (it moves by ~2e-6 of the excitation in 0.01 s).",
            "* The bridge non-linearity switch runs the load cell's `linear` version (the exact cell's zero-force "
            "sensitivity, leads included) against its exact bridge.",
            "* The paper speed only matters through the reading places: the reader reads every 0.01 in along the "
            "paper (the 0.01-s timing lines at the nominal 1 in/s). Paper-speed error itself is not modelled by "
            "`hardware.visicorder` (time is read from the timing lines).", "",
            "## Run", "",
            f"{X.shape[0] + (len(oat_rows) * R)} samples, instrument chain at 1/{decimate} of the internal rate. "
            f"Timings, date, host and executor: {TIMINGS}.",
        ]
        out.write_text("summary.md", "\n".join(lines) + "\n")
        out.write_timings(executor, [f"* base response: {t_base:.1f} s",
                                     f"* {X.shape[0] + (len(oat_rows) * R)} samples: {t_tasks:.1f} s",
                                     f"* total: {time.perf_counter() - t_start:.1f} s"])
    return out.files
