"""The specimen of the Python API: ``virtual_lab.Specimen`` and ``virtual_lab.contact``.

A :class:`Specimen` is built through :func:`~virtual_lab.specimen.factory.make_specimen` (a
regular array of spheres, or the deformation hypothesis with :meth:`Specimen.hypothesis`)
and runs the drivers of :mod:`virtual_lab.specimen.drivers` on its model; the results are
:class:`~virtual_lab.specimen.results.StressStrainCurve` objects.  Every value may be an SI
number (or an array of them: parameter sets), a text with its unit (``"30 psi"``) or a pint
Quantity (:func:`virtual_lab.units.to_si`); bare numbers never import pint.
"""

from __future__ import annotations

import copy

import numpy as np

from ..errors import InputError
from ..units import to_si
from . import drivers
from .arrays import ARRAY_NAMES
from .base import SpecimenModel
from .contact import Material, contact_path
from .factory import DEFAULT_RADIUS, make_specimen
from .results import ContactResponse, StressStrainCurve

PARTICULATE_UNITS = {"modulus": "Pa", "poisson": "-", "friction": "-", "radius": "m"}
HYPOTHESIS_UNITS = {"K1": "-", "K2": "Pa", "K3": "-"}
_KINDS = {"Pa": "stress", "-": "dimensionless", "m": "length"}


def _parameter_sets(values: dict) -> dict:
    """SI parameters broadcast together to (P,) arrays; InputError if their shapes do not."""
    try:
        arrays = np.broadcast_arrays(*(np.asarray(v, float) for v in values.values()))
    except ValueError:
        shapes = {k: np.shape(v) for k, v in values.items()}
        raise InputError(", ".join(values), shapes, "numbers or arrays of shapes that broadcast together") from None
    return {k: a.ravel().copy() for k, a in zip(values, arrays)}


class Specimen:
    """A virtual specimen: a regular array of equal elastic spheres (report 99-1, Chapter III).

    Parameters (each a number in SI, an array of numbers — one parameter set each, broadcast
    together —, a text with its unit such as ``"10e6 psi"``, or a pint Quantity):

    array       : ``"loose-planar"``, ``"dense-planar"``, ``"loose-3d"`` or ``"fcc"``
    formulation : ``"consistent"`` (Love–Weber stresses, affine kinematics, full contact
                  history; the default) or ``"published"`` (the report's equations)
    tangential  : ``"mindlin-deresiewicz"`` (default) or ``"no-slip"``
    modulus     : Young's modulus E of the spheres [Pa], > 0
    poisson     : Poisson's ratio ν [-], 0 <= ν < 0.5
    friction    : friction coefficient f [-], >= 0
    radius      : sphere radius r [m], > 0; default 0.00254 (0.1 in; the strains do not depend on it)

    ``Specimen.hypothesis(K1, K2, K3)`` makes the deformation-hypothesis specimen (Eq 1.1) and
    ``Specimen.from_model(model)`` wraps any :class:`~virtual_lab.specimen.base.SpecimenModel`.
    Tests: :meth:`triaxial`, :meth:`one_dimensional`, :meth:`proportional`, :meth:`path`
    (or :meth:`curve` by name); each starts from the stress-free state, so the same call gives
    the same curve every time.  ``model`` is the underlying model; ``new_model()`` a fresh copy
    (what the rig receives).
    """

    def __init__(self, array: str, formulation: str = "consistent", tangential: str = "mindlin-deresiewicz", *,
                 modulus, poisson, friction, radius=DEFAULT_RADIUS):
        if array not in ARRAY_NAMES:
            raise InputError("array", array, "one of " + ", ".join(ARRAY_NAMES))
        given = {"modulus": modulus, "poisson": poisson, "friction": friction, "radius": radius}
        si = {k: to_si(v, _KINDS[PARTICULATE_UNITS[k]], k) for k, v in given.items()}
        sets = _parameter_sets(si)
        Material(*sets.values())  # the allowed ranges, blamed on the parameter's name
        recipe = {"model": "particulate", "array": array, "formulation": formulation, "tangential": tangential, **si}
        self._setup(recipe, make_specimen(**recipe), sets, PARTICULATE_UNITS,
                    f"{array} array, {formulation} formulation, {tangential} contacts")
        self.array, self.formulation, self.tangential = array, formulation, tangential

    def _setup(self, recipe: dict | None, model, sets: dict, units: dict, description: str) -> None:
        self._recipe = recipe  # make_specimen's arguments (None: a wrapped model)
        self._model = model
        self._sets = sets
        self.parameter_units = dict(units)
        self.description = description

    @classmethod
    def hypothesis(cls, K1, K2, K3) -> "Specimen":
        """The deformation-hypothesis specimen (report 99-1 Eq 1.1): ``K1`` [-] (-1 < K1 < 0.5),
        ``K2`` [Pa] (> 0, the modulus of deformation at zero lateral pressure), ``K3`` [-]
        (>= 0, its rise with the lateral pressure); numbers, arrays (parameter sets), texts
        with their unit or pint Quantities."""
        si = {k: to_si(v, _KINDS[HYPOTHESIS_UNITS[k]], k) for k, v in (("K1", K1), ("K2", K2), ("K3", K3))}
        sets = _parameter_sets(si)
        recipe = {"model": "hypothesis", **si}
        specimen = cls.__new__(cls)
        specimen._setup(recipe, make_specimen(**recipe), sets, HYPOTHESIS_UNITS, "deformation hypothesis (Eq 1.1)")
        specimen.array = specimen.tangential = None
        specimen.formulation = "deformation-hypothesis"
        return specimen

    @classmethod
    def from_model(cls, model, description: str = "") -> "Specimen":
        """Wrap a specimen model (any :class:`~virtual_lab.specimen.base.SpecimenModel`, SI
        inside) so that the API's tests and the rig take it; ``description`` names it in plots."""
        if not isinstance(model, SpecimenModel):
            raise InputError("model", type(model).__name__, "an object satisfying virtual_lab.specimen.base.SpecimenModel")
        specimen = cls.__new__(cls)
        specimen._setup(None, model, {}, {}, description or type(model).__name__)
        for name in ("array", "formulation", "tangential"):
            setattr(specimen, name, getattr(model, name, None))
        return specimen

    # ------------------------------------------------------------------ model
    @property
    def model(self):
        """The underlying specimen model (SI inside; the tests below reset it each time)."""
        return self._model

    def new_model(self):
        """A fresh model with the same parameters (SI inside; from the factory, or a deep copy
        for a model wrapped with :meth:`from_model`), e.g. for a rig that keeps its own state."""
        if self._recipe is None:
            return copy.deepcopy(self._model)
        return make_specimen(**self._recipe)

    @property
    def P(self) -> int:
        """Number of parameter sets [-]."""
        return int(self._model.P)

    @property
    def parameters(self) -> dict:
        """The parameters in SI (floats for one set, (P,) arrays for several); units in
        ``parameter_units``."""
        return {k: (float(v[0]) if v.size == 1 else v.copy()) for k, v in self._sets.items()}

    # ------------------------------------------------------------------ tests
    def _confining(self, sigma3, per_set: bool = True):
        s3 = to_si(sigma3, "stress", "sigma3")
        if np.ndim(s3) == 0:
            return s3
        if not per_set or np.shape(s3) != (self.P,):
            allowed = f"one confining pressure [Pa]{f' or one per parameter set ({self.P},)' if per_set else ''}"
            raise InputError("sigma3", sigma3, allowed)
        return s3

    def _result(self, curve) -> StressStrainCurve:
        return StressStrainCurve(curve, self._sets, self.parameter_units, self.description)

    def curve(self, test: str, sigma3, dsigma1, ratio=None) -> StressStrainCurve:
        """The test named ``test`` (``"triaxial"``, ``"one-dimensional"`` or ``"proportional"``
        with its ``ratio`` m [-]) from the hydrostatic state ``sigma3`` [Pa] (one value, or one
        per parameter set) through the increments ``dsigma1`` [Pa] of σ1."""
        s3 = self._confining(sigma3)
        d = to_si(dsigma1, "stress", "dsigma1")
        if ratio is not None:
            ratio = to_si(ratio, "dimensionless", "ratio")
            if np.ndim(ratio):
                raise InputError("ratio", ratio, "one number m = Δσ3/Δσ1 [-], 0 <= m <= 1000")
        return self._result(drivers.run_test(self._model, test, s3, np.asarray(d, float), ratio))

    def triaxial(self, sigma3, dsigma1) -> StressStrainCurve:
        """Triaxial test: the confining pressure ``sigma3`` [Pa] held (one value, or one per
        parameter set), σ1 = σ3 + Δσ1 for each increment of ``dsigma1`` [Pa] (in any order:
        unloading and reloading too); strains from the hydrostatic state."""
        return self.curve("triaxial", sigma3, dsigma1)

    def one_dimensional(self, sigma3, dsigma1) -> StressStrainCurve:
        """One-dimensional compression from the hydrostatic state ``sigma3`` [Pa]: ε3 held at
        its hydrostatic value under σ1 = σ3₀ + Δσ1 for each increment of ``dsigma1`` [Pa], σ3
        solved at each increment (it slides when ε3 cannot be held elastically)."""
        return self.curve("one-dimensional", sigma3, dsigma1)

    def proportional(self, sigma3, dsigma1, ratio) -> StressStrainCurve:
        """Proportional loading from the hydrostatic state ``sigma3`` [Pa]: Δσ3 = m Δσ1 for each
        increment of ``dsigma1`` [Pa], with the stress-path slope ``ratio`` m [-] (Eq 2.5; from
        σ3₀ = 0 it is σ3/σ1 = m; m = 1 is hydrostatic compression)."""
        return self.curve("proportional", sigma3, dsigma1, ratio)

    def path(self, sigma3, points) -> StressStrainCurve:
        """An arbitrary stress path from the hydrostatic state ``sigma3`` [Pa] (one value)
        through the absolute stress points ``points`` [(σ1, σ3), ...] [Pa], unloading and
        reloading included (report 99-1 Recommendation 6)."""
        s3 = self._confining(sigma3, per_set=False)
        pts = to_si(points, "stress", "path")
        return self._result(drivers.stress_path(self._model, s3, pts))

    def __repr__(self) -> str:
        sets = f", {self.P} parameter sets" if self.P > 1 else ""
        values = ", ".join(f"{k} = {v:g} {self.parameter_units[k]}".rstrip(" -") for k, v in self.parameters.items()
                           if np.ndim(v) == 0)
        return f"<Specimen {self.description}{': ' + values if values else ''}{sets}>"


def contact(N, T, *, modulus, poisson, friction, radius, tangential: str = "mindlin-deresiewicz") -> ContactResponse:
    """One contact of two identical elastic spheres (Hertz normal, Mindlin–Deresiewicz
    tangential with full history; report 99-1 Eq 2.1–2.4) driven through the force points
    (``N[k]``, ``T[k]``) [N]; material ``modulus`` [Pa], ``poisson`` [-], ``friction`` [-],
    ``radius`` [m] (single values: numbers in SI, texts with units or pint Quantities);
    ``tangential`` ``"mindlin-deresiewicz"`` or ``"no-slip"``."""
    given = {"modulus": modulus, "poisson": poisson, "friction": friction, "radius": radius}
    si = {k: to_si(v, _KINDS[PARTICULATE_UNITS[k]], k) for k, v in given.items()}
    for k, v in si.items():
        if np.ndim(v):
            raise InputError(k, v, "one value (a single contact)")
    mat = Material(si["modulus"], si["poisson"], si["friction"], si["radius"])
    values = contact_path(mat, to_si(N, "force", "N"), to_si(T, "force", "T"), tangential)
    return ContactResponse(values, si, tangential)
