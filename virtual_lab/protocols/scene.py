"""The scene's fidelity: how the dispatcher runs each load cycle, as one typed object.

DESIGN.md "Scenes and fidelity": model only what the observables need.  The choices are

* ``policy``                    ``"auto"`` (the shortcuts below) or ``"full"`` (the reference
                                the shortcuts are measured against);
* ``specimen_only_unrecorded``  a cycle with nothing recorded moves only the specimen (peak,
                                then rest: ``Rig.advance``), not the hydraulic pulse of the chain;
* ``jump``                      once the specimen has shaken down — its strains repeat to
                                ``shakedown_tolerance`` (relative) on ``shakedown_cycles``
                                consecutive cycles — the cycles up to the next observation are
                                jumped in closed form (``Rig.jump``);
* ``components``                the rig's component versions (``[fidelity]`` of the rig file).

A recorded cycle always runs the whole instrument chain.  :meth:`SceneFidelity.to_start` writes
the object into a run file's start block — typed in ``metadata["scene fidelity"]``, and as the
readable ``scene.*`` / ``component.*`` / ``run`` entries of ``Start.fidelity`` — and
:func:`scene_fidelity_of` reads it back (resume compares the two).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from ..errors import InputError
from ..events import Event
from ..records import Start

POLICIES = ("auto", "full")
#: relative change of the specimen strains below which a cycle repeats the previous one
SHAKEDOWN_TOL = 1e-13
#: consecutive repeating cycles that make a specimen shaken down
SHAKEDOWN_CYCLES = 2
METADATA_KEY = "scene fidelity"


@dataclass(frozen=True)
class SceneFidelity:
    policy: str = "auto"
    specimen_only_unrecorded: bool = True
    jump: bool = True
    shakedown_tolerance: float = SHAKEDOWN_TOL
    shakedown_cycles: int = SHAKEDOWN_CYCLES
    components: tuple[tuple[str, str], ...] = ()

    def __post_init__(self):
        if self.policy not in POLICIES:
            raise InputError("--fidelity", self.policy, " or ".join(POLICIES))
        if not (isinstance(self.shakedown_tolerance, float) and math.isfinite(self.shakedown_tolerance)
                and self.shakedown_tolerance >= 0):
            raise InputError("scene.shakedown_tolerance", self.shakedown_tolerance, "a finite number >= 0")
        if isinstance(self.shakedown_cycles, bool) or not isinstance(self.shakedown_cycles, int) or self.shakedown_cycles < 1:
            raise InputError("scene.shakedown_cycles", self.shakedown_cycles, "an integer >= 1")
        object.__setattr__(self, "components", tuple((str(k), str(v)) for k, v in dict(self.components).items()))

    @classmethod
    def for_policy(cls, policy: str, components=()) -> SceneFidelity:
        """``"auto"``: both shortcuts; ``"full"``: neither.  ``components``: the rig's
        ``{component: version}``."""
        if policy not in POLICIES:
            raise InputError("--fidelity", policy, " or ".join(POLICIES))
        auto = policy == "auto"
        return cls(policy, specimen_only_unrecorded=auto, jump=auto, components=tuple(dict(components).items()))

    def to_metadata(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["components"] = dict(self.components)
        return out

    def descriptions(self) -> dict[str, str]:
        """The readable form kept in ``Start.fidelity`` (what the records model calls the
        fidelity chosen for each part)."""
        return {**{f"component.{k}": v for k, v in self.components},
                "scene.unrecorded cycles": "specimen only" if self.specimen_only_unrecorded
                else "specimen through the hydraulic pulse",
                "scene.shaken-down cycles": "jumped in closed form" if self.jump else "simulated",
                "scene.recorded cycles": "whole instrument chain",
                "scene.haversine pulses": "servo-controlled ram (ideal hydraulics)",
                "run": self.policy}

    def to_start(self, start: Start) -> Start:
        """``start`` with this scene fidelity written into it (the one writer)."""
        return replace(start, fidelity={**start.fidelity, **self.descriptions()},
                       metadata={**start.metadata, METADATA_KEY: self.to_metadata()})

    def differences(self, other: SceneFidelity) -> list[str]:
        """``"name: mine -> other's"`` for every choice that differs."""
        return [f"{f.name} {getattr(self, f.name)!r} -> {getattr(other, f.name)!r}" for f in fields(self)
                if getattr(self, f.name) != getattr(other, f.name)]


def scene_fidelity_of(start: Start) -> SceneFidelity | None:
    """The scene fidelity a run file was made with (the one reader); None for a record the
    replay engine did not write.  Files of engines that wrote only ``Start.fidelity`` give the
    policy's choices with today's tolerances."""
    md = start.metadata.get(METADATA_KEY)
    if isinstance(md, dict):
        known = {f.name for f in fields(SceneFidelity)}
        args = {k: v for k, v in md.items() if k in known}
        args["components"] = tuple(dict(args.get("components", {})).items())
        try:
            return SceneFidelity(**args)
        except (InputError, TypeError):
            raise InputError(f"start.metadata.{METADATA_KEY}", md, "a scene fidelity record of virtual_lab") from None
    if start.fidelity.get("run") in POLICIES:
        comps = {k[len("component."):]: v for k, v in start.fidelity.items() if k.startswith("component.")}
        return SceneFidelity.for_policy(start.fidelity["run"], comps)
    return None


class Shakedown:
    """Detects a shaken-down specimen from the strain state after each simulated cycle."""

    def __init__(self, scene: SceneFidelity):
        self.tolerance, self.needed = scene.shakedown_tolerance, scene.shakedown_cycles
        self.reset()

    def reset(self):
        self.previous, self.repeats = None, 0

    def observe(self, key: np.ndarray):
        prev = self.previous
        if prev is not None and np.all(np.abs(key - prev) <= self.tolerance * max(np.abs(key).max(), 1e-300)):
            self.repeats += 1
        else:
            self.repeats = 0
        self.previous = key

    @property
    def shaken_down(self) -> bool:
        return self.repeats >= self.needed


# ----------------------------------------------------------------------------- the DEM's surrogate
#: start-block metadata key of the surrogate that carries a DEM specimen's unrecorded cycles
SURROGATE_KEY = "dem surrogate"


def surrogate_calibration(program, step) -> dict | None:
    """The ``surrogate`` argument of ``make_specimen`` for a ``specimen model=dem`` line
    (``steps.DemSpecimenStep``) in ``program``: DEM curves at the step's ``calibrate`` σ3, or at
    every σ3 the protocol runs load cycles at, up to its largest deviator (cyclic plus seating).
    None when every load cycle is recorded: the DEM runs them all, no surrogate is needed."""
    from .commands import Advance, Record, SetConfining, SetContact

    if not any(isinstance(c, Advance) for c in program.commands()):
        return None
    sigma3, contact, pressures, deviator = program.initial_sigma3, 0.0, set(), 0.0
    for c in program.commands():
        if isinstance(c, SetConfining):
            sigma3 = c.sigma3
        elif isinstance(c, SetContact):
            contact = c.contact
        elif isinstance(c, (Advance, Record)):
            pressures.add(float(sigma3))
            deviator = max(deviator, c.pulse.deviator + contact)
    chosen = tuple(step.calibrate) or tuple(sorted(p for p in pressures if p > 0))
    if not chosen or deviator <= 0:
        raise InputError("specimen.calibrate", chosen, "load cycles with a deviator > 0 at a confining pressure > 0 "
                         "(the DEM's surrogate is calibrated at them)")
    return {"sigma3": chosen, "deviator": deviator, "levels": step.levels, "held_out_sigma3": tuple(step.held_out),
            "surrogate": step.surrogate, "outside": step.outside,
            **({"selection_sigma3": tuple(step.select)} if step.select else {})}


def surrogate_to_start(start: Start, record: dict) -> Start:
    """``start`` with the surrogate's calibration and measured error (``DemWithSurrogate.record``)
    written into it: typed in ``metadata["dem surrogate"]`` and readable in ``Start.fidelity``."""
    err = record["held_out_error"]
    k = record["constants"]
    if record.get("surrogate", "hypothesis") == "table":
        lo, hi = k["sigma3 range [Pa]"]
        what = (f"interpolation table over sigma3 and the deviator of {k['samples']} DEM points, sigma3 {lo:.6g} to "
                f"{hi:.6g} Pa; outside it: {k['outside']} (reach {k['reach']:g})")
    else:
        what = f"deformation hypothesis (Eq 1.1): K1 = {k['K1']:.6g}, K2 = {k['K2']:.6g} Pa, K3 = {k['K3']:.6g}"
    other = "; ".join(f"{name} would give eps1 {e['eps1_max']:.3e}, eps3 {e['eps3_max']:.3e}"
                      for name, e in record.get("other surrogates' held-out error", {}).items() if "eps1_max" in e)
    points, choice = "held-out DEM points", {}
    if record.get("surrogate requested") == "auto":
        sel = record.get("selection error", {})
        n = next((e["points"] for e in sel.values() if "points" in e), 0)
        scores = "; ".join(f"{name} eps1 {e['eps1_max']:.3e}, eps3 {e['eps3_max']:.3e}" if "eps1_max" in e
                           else f"{name} not built" for name, e in sel.items())
        choice = {"specimen.surrogate choice": f"auto: the smaller largest error on {n} selection DEM points "
                                               f"(not used for the error below): {scores}"}
        points = "test DEM points (held out of the fit and of the choice)"
    text = {"specimen.recorded cycles": "DEM specimen (LAMMPS)",
            "specimen.unrecorded cycles": f"surrogate calibrated on the DEM specimen: {what}",
            "specimen.surrogate": record.get("surrogate", "hypothesis"), **choice,
            "specimen.surrogate error": f"{record.get('surrogate', 'hypothesis')}: {points}: {err['points']}, "
                                        f"largest error eps1 {err['eps1_max']:.3e}, eps3 {err['eps3_max']:.3e} "
                                        "(relative to the largest DEM increment)" + (f"; {other}" if other else "")}
    return replace(start, fidelity={**start.fidelity, **text}, metadata={**start.metadata, SURROGATE_KEY: record})


# ----------------------------------------------------------------------------- the DEM servo's reports
#: event kind of one DEM servo point of a recorded cycle (the run file's events table)
SERVO_POINT = "dem_servo_point"
_SERVO_FIELDS = ("stress_error", "unbalanced", "steps", "moves", "sliding", "contacts", "target_sigma1", "target_sigma3")


def servo_log(specimen) -> list | None:
    """The DEM servo's per-point reports of ``specimen`` (a ``DemSpecimen`` or the DEM of a
    ``DemWithSurrogate``), None for a specimen without a servo."""
    log = getattr(getattr(specimen, "dem", specimen), "reports", None)
    return log if isinstance(log, list) else None


def servo_events(specimen, since: int, repetition: int, label: str = "") -> list:
    """One Event :data:`SERVO_POINT` per DEM servo point of ``specimen`` from report ``since`` on
    (the points of a recorded cycle: the one bringing the DEM back to the present stresses and the
    cycle's own), ``step`` the cycle's repetition; the values are the convergence report's
    (stress error and unbalanced-force ratio, relative; time steps; servo moves; sliding fraction;
    contacts; target stresses [Pa]) and ``converged``; ``detail`` why a point did not converge."""
    log = servo_log(specimen) or []
    out = []
    for i in range(since, len(log)):
        r = log[i]
        values = {"point": i, "cycle label": label, "converged": bool(r.get("converged", False))}
        values.update({k: r[k] for k in _SERVO_FIELDS if isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool)})
        out.append(Event(SERVO_POINT, step=int(repetition), values=values, detail=str(r.get("reason", ""))))
    return out


def servo_points(record) -> list[dict]:
    """The DEM servo's per-point reports of a run file's recorded cycles (:func:`servo_events`), as
    rows: ``repetition`` and the event's values (the reader's view of what the rig wrote)."""
    return [{"repetition": e.step, **e.values, "detail": e.detail} for e in record.events if e.kind == SERVO_POINT]
