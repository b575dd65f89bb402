"""The DEM specimen where the scene records, its surrogate elsewhere (issue 14, item 4;
DESIGN.md "Scenes and fidelity": an expensive specimen runs only where the scene records).

:func:`calibrate` runs the DEM specimen's own triaxial curves from the hydrostatic state at the
stresses a protocol uses and builds the surrogate on half of their points; the other half — the
deviators between the fitted ones, and any σ3 held out whole — measures the surrogate's error
against the DEM (:class:`Calibration`).  Two surrogates (:data:`SURROGATES`): ``"table"``
(:mod:`.table`, the DEM points interpolated in σ3 and the deviator) and ``"hypothesis"`` (the
deformation hypothesis, Eq 1.1, :mod:`.surrogate`); the calibration measures the other one's
error on the same points too (``Calibration.alternatives``, no DEM cost).

``"auto"`` (:data:`CHOICES`, the default) chooses between them per run on a *selection* set of
DEM points and reports the chosen one's error on a separate *test* set, so the reported error
is not biased by the choice (a choice made on the points that measure it would report the
smaller of two noisy errors): both are fitted on the same points, the one of the smaller
:func:`selection_score` on the selection points is taken (ties: the first of
:data:`SURROGATES`), and its error — and the other's, for comparison — is measured on the test
points only.  The selection points are the DEM curves at ``selection_sigma3`` when given; else
(:func:`split_held_out`) the held-out points ordered by (σ3, Δσ1), dealt alternately to the
selection (the 1st, 3rd, ...) and to the test set (the 2nd, 4th, ...): no extra DEM point, both
sets span the held-out deviators and σ3.  On the shipped fcc scene's DEM points the table is
chosen (largest selection error 0.46 % against the hypothesis' 13.8 %; docs/dem.md "Surrogate").

:class:`DemWithSurrogate` is one specimen model (:class:`~virtual_lab.specimen.base.SpecimenModel`)
holding both: :meth:`~DemWithSurrogate.use_surrogate` says which one carries the next loads (the rig
calls it before each cycle: the surrogate on unrecorded cycles, the DEM on recorded ones).  The
strains stay continuous across a switch: the model taking over is brought to the present
stresses (the DEM by its servo, from the state it was left in; the surrogate in closed form) and
its strains are counted on from the strains of the moment, so the strain accumulated on the
surrogate's cycles is the surrogate's and a recorded cycle's increments are the DEM's.  Both
surrogates are elastic: they carry no permanent strain and no hysteresis, which the DEM may have.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from ..base import SequentialPath
from ..models import ELASTIC
from .surrogate import HypothesisFit, errors, fit
from .table import OUTSIDE, TableFit, fit_table

MAX_LEVELS = 50
#: the surrogates of the DEM specimen (``auto`` chooses between them; ties go to the first)
SURROGATES = ("table", "hypothesis")
#: what a protocol line or ``make_specimen`` accepts as ``surrogate``; the first is the default
CHOICES = ("auto",) + SURROGATES
DEFAULT = CHOICES[0]
_NAMES = {"table": "interpolation table over sigma3 and the deviator (specimen.dem.table)",
          "hypothesis": "deformation hypothesis, Eq 1.1 (specimen.dem.surrogate)"}


@dataclass(frozen=True)
class Calibration:
    """The surrogate's constants and its measured error.

    ``fit``: the :class:`~.surrogate.HypothesisFit` or the :class:`~.table.TableFit`; ``held_out``: :func:`~.surrogate.errors` at
    the held-out points; ``sigma3`` [Pa] the confining pressures of the DEM curves, ``held_out_sigma3``
    those held out whole; ``dsigma1`` [Pa] the deviators of each curve (the odd ones held out);
    ``dem_points`` and ``dem_steps`` the DEM's cost; ``fitted`` and ``held`` the DEM samples
    (σ3, Δσ1, Δε1, Δε3) of the fit and of the error; ``hydrostatic`` ((σ3, ε1, ε3), ...) the DEM's
    hydrostatic strains at the calibration pressures; ``alternatives`` {surrogate: held-out error}
    of the surrogates not chosen, fitted on the same points.

    With ``requested == "auto"`` (module docstring) ``held`` and ``held_out`` are the *test*
    points and the chosen surrogate's error there; ``selection`` the DEM samples the choice was
    made on (the curves at ``selection_sigma3``, or every other held-out point), and
    ``selection_errors`` ((surrogate, error on them), ...) of both candidates.  ``requested``
    None: the surrogate was named, no selection (the run file's entries as before ``auto``)."""

    fit: HypothesisFit | TableFit
    held_out: dict
    sigma3: tuple
    held_out_sigma3: tuple
    dsigma1: tuple
    dem_points: int
    dem_steps: int
    fitted: tuple = ()
    held: tuple = ()
    hydrostatic: tuple = ()
    alternatives: tuple = ()
    requested: str | None = None
    selection: tuple = ()
    selection_errors: tuple = ()
    selection_sigma3: tuple = ()

    @property
    def kind(self) -> str:
        return "table" if isinstance(self.fit, TableFit) else "hypothesis"

    def hydrostatic_error(self) -> float | None:
        """The table's hydrostatic strains against the DEM's at the σ3 held out whole: the largest
        |table − DEM| / |DEM| of ε1 and ε3 (None for the hypothesis, or with none held out)."""
        if self.kind != "table":
            return None
        worst = None
        for s3, *dem in self.hydrostatic:
            if s3 in self.held_out_sigma3:
                h, _ = self.fit.hydrostatic(s3)
                dem = np.asarray(dem, float)
                worst = max(worst or 0.0, float(np.max(np.abs(h - dem) / np.maximum(np.abs(dem), 1e-300))))
        return worst

    def to_dict(self) -> dict:
        out = self._named_dict()
        if self.requested != "auto":
            return out
        out.update({
            "surrogate requested": "auto",
            "selection rule": SELECTION_RULE + (" (the DEM curves at the selection sigma3)" if self.selection_sigma3
                                                else " (every other held-out point: the 1st, 3rd, ... by sigma3, "
                                                     "dsigma1; the 2nd, 4th, ... are the test points)"),
            "selection error": {k: dict(v) for k, v in self.selection_errors},
            "selection sigma3 [Pa]": list(self.selection_sigma3),
            "selection samples [sigma3 Pa, dsigma1 Pa, deps1, deps3]": [list(x) for x in self.selection],
            "error measure": "largest |surrogate - DEM| of each strain increment over the test points (held out of "
                             "the fit and of the choice), relative to the largest |DEM increment| among them"})
        return out

    def _named_dict(self) -> dict:
        return {"surrogate": self.kind, "constants": self.fit.to_dict(), "held_out_error": dict(self.held_out),
                "other surrogates' held-out error": {k: dict(v) for k, v in self.alternatives},
                "sigma3 [Pa]": list(self.sigma3), "held_out_sigma3 [Pa]": list(self.held_out_sigma3),
                "dsigma1 [Pa]": list(self.dsigma1), "dem_points": self.dem_points, "dem_steps": self.dem_steps,
                "fitted samples [sigma3 Pa, dsigma1 Pa, deps1, deps3]": [list(x) for x in self.fitted],
                "held-out samples [sigma3 Pa, dsigma1 Pa, deps1, deps3]": [list(x) for x in self.held],
                "hydrostatic [sigma3 Pa, eps1, eps3]": [list(x) for x in self.hydrostatic],
                "hydrostatic held-out error": self.hydrostatic_error(),
                "model": _NAMES[self.kind],
                "error measure": "largest |surrogate - DEM| of each strain increment over the held-out points, "
                                 "relative to the largest |DEM increment| among them"}


def calibration_levels(deviator: float, levels: int) -> np.ndarray:
    """The deviators of a calibration curve: 2·levels equal steps up to ``deviator`` [Pa]; the
    even ones are fitted, the odd ones held out."""
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or not 2 <= levels <= MAX_LEVELS:
        raise InputError("levels", levels, f"an integer 2 <= N <= {MAX_LEVELS}")
    if not (np.isfinite(deviator) and deviator > 0):
        raise InputError("deviator", deviator, "a largest deviator > 0 [Pa]")
    return deviator * np.arange(1, 2 * levels + 1) / (2 * levels)


class _Hydrostatic:
    """The model, keeping the strains of its last hydrostatic state (the table's H(σ3))."""

    def __init__(self, model):
        self.model, self.strains = model, None

    def hydrostatic(self, p):
        ok = self.model.hydrostatic(p)
        self.strains = self.model.eps[0].copy() if bool(np.all(ok)) else None
        return ok

    def __getattr__(self, name):
        return getattr(self.model, name)


def check_surrogate(surrogate, outside="extend", selection_sigma3=()) -> None:
    """The usual one-line error for a surrogate or an extrapolation policy not known, or for
    selection pressures given with a named surrogate (they are ``auto``'s)."""
    if surrogate not in CHOICES:
        raise InputError("surrogate", surrogate, "one of " + ", ".join(CHOICES))
    if outside not in OUTSIDE:
        raise InputError("outside", outside, "one of " + ", ".join(OUTSIDE))
    if np.size(selection_sigma3) and surrogate != "auto":
        raise InputError("selection_sigma3", np.asarray(selection_sigma3, float).ravel().tolist(),
                         "none unless surrogate is 'auto' (the selection points choose between the surrogates)")


def _build(kind, fitted, hydro, outside):
    return fit_table(fitted, hydro, outside=outside) if kind == "table" else fit(fitted)


#: how ``auto`` compares the candidates on the selection points
SELECTION_RULE = ("the surrogate of the smaller selection score: the larger of eps1_max and eps3_max (errors "
                  "relative to the largest DEM increment) on the selection points; ties to the first of table, "
                  "hypothesis")


def selection_score(err: dict) -> float:
    """The number ``auto`` minimises: the larger of the two strains' largest relative errors
    (:func:`~.surrogate.errors`); infinite for a candidate that could not be built."""
    if "eps1_max" not in err:
        return np.inf
    return max(float(err["eps1_max"]), float(err["eps3_max"]))


def split_held_out(held) -> tuple[list, list]:
    """(selection, test): the held-out DEM samples (σ3, Δσ1, Δε1, Δε3) ordered by σ3 and Δσ1,
    dealt alternately — the 1st, 3rd, ... to the selection, the 2nd, 4th, ... to the test set."""
    ordered = sorted(held, key=lambda x: (x[0], x[1]))
    return ordered[0::2], ordered[1::2]


def _choose(fitted, hydro, outside, selection):
    """The candidate of the smaller :func:`selection_score` on ``selection`` (ties: the first of
    :data:`SURROGATES`), and ((surrogate, selection error), ...) of every candidate."""
    built, errs, first_exc = {}, [], None
    for k in SURROGATES:
        try:
            built[k] = _build(k, fitted, hydro, outside)
            errs.append((k, errors(built[k], selection)))
        except InputError as exc:  # this one cannot be built on these points: say so, choose the other
            first_exc = first_exc or exc
            errs.append((k, {"not built": str(exc)}))
    scores = [selection_score(e) for _, e in errs]
    if not built:
        raise first_exc
    best = SURROGATES[int(np.argmin(scores))]
    return best, built[best], tuple(errs)


def _pressures(values, field):
    out = sorted({float(s) for s in np.atleast_1d(np.asarray(values, float))})
    for s in out:
        if not (np.isfinite(s) and s > 0):
            raise InputError(field, s, "confining pressures > 0 [Pa]")
    return out


def calibrate(dem, sigma3, deviator: float, levels: int = 3, held_out_sigma3=(), surrogate: str = DEFAULT,
              outside: str = "extend", selection_sigma3=()) -> Calibration:
    """Build the surrogate ``surrogate`` (:data:`CHOICES`; ``outside`` the table's
    extrapolation policy, :mod:`.table`) on the DEM specimen ``dem`` (module docstring): a
    triaxial curve from the hydrostatic state at each σ3 of ``sigma3``, ``held_out_sigma3`` and
    (``auto`` only) ``selection_sigma3`` [Pa] through :func:`calibration_levels`; the model is
    left at the last curve's end (the rig's ``hydrostatic`` starts it afresh)."""
    from ..drivers import run_test

    check_surrogate(surrogate, outside, selection_sigma3)
    fit_s3 = _pressures(sigma3, "calibrate")
    sel_s3 = [s for s in _pressures(selection_sigma3, "selection_sigma3") if s not in fit_s3]
    held_s3 = [s for s in _pressures(held_out_sigma3, "calibrate") if s not in fit_s3 and s not in sel_s3]
    if not fit_s3:
        raise InputError("calibrate", "[]", "at least one confining pressure")
    d = calibration_levels(deviator, levels)
    fitted, held, selection, hydro = [], [], [], {}
    steps0, points0 = sum(r["steps"] for r in dem.reports), len(dem.reports)
    watched = _Hydrostatic(dem)
    for s3 in fit_s3 + held_s3 + sel_s3:
        curve = run_test(watched, "triaxial", s3, d)
        if watched.strains is not None:
            hydro[s3] = tuple(float(e) for e in watched.strains)
        for k, row in enumerate(curve.rows(0)):
            if row.get("eps1") is None or row.get("state") == "failed":
                continue
            sample = (s3, float(row["dsigma1"]), float(row["eps1"]), float(row["eps3"]))
            (fitted if k % 2 == 1 and s3 in fit_s3 else selection if s3 in sel_s3 else held).append(sample)
    built = from_samples(fitted, held, hydro, surrogate, outside, selection if sel_s3 else None)
    return Calibration(sigma3=tuple(fit_s3), held_out_sigma3=tuple(held_s3), dsigma1=tuple(float(x) for x in d),
                       dem_points=len(dem.reports) - points0, dem_steps=sum(r["steps"] for r in dem.reports) - steps0,
                       fitted=tuple(fitted), hydrostatic=tuple((s, *h) for s, h in sorted(hydro.items())),
                       selection_sigma3=tuple(sel_s3), **built)


def from_samples(fitted, held, hydrostatic=None, surrogate: str = DEFAULT, outside: str = "extend",
                 selection=None) -> dict:
    """The surrogate built on DEM samples (σ3, Δσ1, Δε1, Δε3) already measured — ``fitted``, the
    ``held`` out ones and the ``hydrostatic`` strains {σ3: (ε1, ε3)} — as the :class:`Calibration`
    fields ``fit``, ``held_out``, ``held``, ``alternatives``, ``requested``, ``selection``,
    ``selection_errors`` (module docstring).  ``auto`` chooses on ``selection`` (None: every other
    held-out point, :func:`split_held_out`) and measures on the rest of ``held``.  What
    :func:`calibrate` does after its DEM curves; a run file's samples replay it without LAMMPS."""
    check_surrogate(surrogate, outside)
    fitted, held, hydro = [tuple(x) for x in fitted], [tuple(x) for x in held], dict(hydrostatic or {})
    if surrogate == "auto" and selection is None:
        selection, held = split_held_out(held)
    selection = [tuple(x) for x in selection or ()]
    if len(fitted) < 3 or not held or (surrogate == "auto" and not selection):
        what = f"{len(fitted)} fitted and {len(held)} held-out DEM points"
        need = "at least 3 fitted points and one held out"
        if surrogate == "auto":
            what += f", {len(selection)} for the selection"
            need = "at least 3 fitted points, one for the selection and one for the test"
        raise InputError("calibrate", what,
                         f"a deviator the DEM specimen carries at every calibration pressure ({need})")
    if surrogate == "auto":
        kind, chosen, selection_errors = _choose(fitted, hydro, outside, selection)
    else:
        kind, selection_errors = surrogate, ()
        chosen = _build(surrogate, fitted, hydro, outside)
    others = []
    for k in SURROGATES:
        if k != kind:
            try:
                others.append((k, errors(_build(k, fitted, hydro, outside), held)))
            except InputError as exc:  # the other one cannot be built on these points: say so
                others.append((k, {"not built": str(exc)}))
    return {"fit": chosen, "held_out": errors(chosen, held), "held": tuple(held), "alternatives": tuple(others),
            "requested": "auto" if surrogate == "auto" else None, "selection": tuple(selection),
            "selection_errors": selection_errors}


class DemWithSurrogate(SequentialPath):
    """The DEM specimen ``dem`` and its calibrated surrogate (module docstring); starts on the DEM."""

    P = 1
    can_unload = True
    formulation = "dem"

    def __init__(self, dem, calibration: Calibration):
        self.dem = dem
        self.calibration = calibration
        self.surrogate = calibration.fit.model()
        self.mode = "dem"
        self._drained = {"dem": 0, "surrogate": 0}
        self.eps = np.zeros((1, 2))
        self._offset = {"dem": np.zeros(2), "surrogate": np.zeros(2)}
        self._stress = np.zeros((1, 2))
        self.switches = 0

    @property
    def active(self):
        return self.dem if self.mode == "dem" else self.surrogate

    @property
    def collapse_halvings(self) -> int:
        """The drivers' halvings locating a collapse: the DEM's while it carries the loads, the
        drivers' default (14: cheap solves) on the surrogate."""
        return getattr(self.dem, "collapse_halvings", 14) if self.mode == "dem" else 14

    def _commit(self) -> None:
        self.eps[0] = self.active.eps[0] + self._offset[self.mode]
        self._stress[0] = self.active.stress()[0]

    def use_surrogate(self, on: bool) -> bool:
        """The surrogate (``on``) or the DEM carries the next loads: the model taking over is
        brought to the present stresses and counts its strains on from the present ones; False
        (and no switch) if the DEM's servo did not converge there."""
        mode = "surrogate" if on else "dem"
        if mode == self.mode:
            return True
        model = self.dem if mode == "dem" else self.surrogate
        s1, s3 = self._stress[0]
        if not bool(np.all(model.solve_stress(s1, s3))):
            return False
        self._offset[mode] = self.eps[0] - model.eps[0]
        self.mode = mode
        self.switches += 1
        return True

    # ------------------------------------------------------------------ SpecimenModel
    def hydrostatic(self, p) -> np.ndarray:
        """The DEM to σ1 = σ3 = p [Pa] from its packing as made; the strains are the DEM's (the
        surrogate is brought to the stresses of the moment when it takes over)."""
        ok = np.asarray(self.dem.hydrostatic(p), bool)
        self.mode = "dem"
        self._offset = {"dem": np.zeros(2), "surrogate": np.zeros(2)}
        self._commit()
        return ok

    def solve_stress(self, s1, s3, active=None) -> np.ndarray:
        ok = np.asarray(self.active.solve_stress(s1, s3, active), bool)
        if ok.all():
            self._commit()
        return ok

    def stress(self) -> np.ndarray:
        return self._stress.copy()

    def status(self) -> np.ndarray:
        return self.dem.status() if self.mode == "dem" else np.array([ELASTIC])

    def open_contacts(self) -> np.ndarray:
        return self.dem.open_contacts() if self.mode == "dem" else np.zeros(1, int)

    def snapshot(self):
        return (self.mode, self.active.snapshot(), self.eps.copy(), self._stress.copy())

    def restore(self, snap, mask) -> None:
        mode, inner, eps, stress = snap
        if mode != self.mode:
            raise InputError("snapshot", mode, f"a snapshot of the model now carrying the loads ({self.mode})")
        if bool(np.asarray(mask).ravel()[0]):
            self.active.restore(inner, mask)
            self.eps[:] = eps
            self._stress[:] = stress

    def close(self) -> None:
        self.dem.close()

    def drain_events(self) -> list:
        """The Events of both models since the last call (the DEM servo's ``servo_not_converged``,
        the table's ``surrogate_extrapolated`` and ``surrogate_refused``); the rig writes them."""
        out = []
        for name, model in (("dem", self.dem), ("surrogate", self.surrogate)):
            events = getattr(model, "events", [])
            out += events[self._drained[name]:]
            self._drained[name] = len(events)
        return out

    def record(self) -> dict:
        """What the run file's start block keeps of the surrogate (:meth:`Calibration.to_dict`)."""
        return self.calibration.to_dict()
