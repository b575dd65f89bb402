"""One factory for specimen models: every place that builds a specimen from names and numbers
(a protocol's ``specimen`` or ``factorial`` line, the command line, ``virtual_lab.Specimen``, a
study) goes through :func:`make_specimen`, so a new model is registered here and nowhere else.

Models (:data:`MODELS`):

``particulate``  a regular array of elastic spheres (:mod:`virtual_lab.specimen.models`):
                 ``array``, ``formulation`` (``consistent`` | ``published``), ``tangential``,
                 ``modulus`` E [Pa], ``poisson`` ν [-], ``friction`` f [-], ``radius`` r [m]
                 (each a number or an array of parameter sets, broadcast together)
``hypothesis``   the deformation hypothesis, Eq 1.1 (:mod:`~virtual_lab.specimen.deformation_hypothesis`):
                 ``K1`` [-], ``K2`` [Pa], ``K3`` [-]
``dem``          a DEM packing on LAMMPS (:class:`~virtual_lab.specimen.dem.model.DemSpecimen`):
                 ``packing`` (a packing file, a ``Packing``, or a dict of the parameters of
                 :func:`~virtual_lab.specimen.dem.generate.make_packing` without the material),
                 ``modulus``, ``poisson``, ``friction`` (default: the packing's material),
                 ``servo`` (``ServoSettings``); ``surrogate`` (a dict of the arguments of
                 :func:`~virtual_lab.specimen.dem.hybrid.calibrate`: ``sigma3``, ``deviator``,
                 ``levels``, ``held_out_sigma3``, ``surrogate`` = ``"auto"`` (default: the smaller
                 error on selection points, its error measured on others) | ``"table"`` |
                 ``"hypothesis"``, ``selection_sigma3`` (``auto`` only), ``outside`` =
                 ``"extend"`` | ``"refuse"``) wraps it with its calibrated surrogate
                 (:class:`~virtual_lab.specimen.dem.hybrid.DemWithSurrogate`)
"""

from __future__ import annotations

from ..errors import InputError
from .base import SpecimenModel

MODELS = ("particulate", "hypothesis", "dem")
#: sphere radius used where none is given [m] (0.1 in; the arrays' strains do not depend on it)
DEFAULT_RADIUS = 0.00254


def make_specimen(model: str = "particulate", *, array: str = "loose-3d", formulation: str = "consistent",
                  tangential: str = "mindlin-deresiewicz", modulus=None, poisson=None, friction=None,
                  radius=DEFAULT_RADIUS, K1=None, K2=None, K3=None, packing=None, servo=None,
                  surrogate=None) -> SpecimenModel:
    """The specimen model named by ``model`` with its parameters (module docstring)."""
    if model == "dem":
        if packing is None:
            raise InputError("packing", None, "a packing file (virtual-lab packing make) or a Packing")
        if surrogate is not None:  # checked before LAMMPS starts
            from .dem.hybrid import DEFAULT, check_surrogate

            if not isinstance(surrogate, dict):
                raise InputError("surrogate", surrogate, "None or a dict of the arguments of specimen.dem.hybrid.calibrate")
            check_surrogate(surrogate.get("surrogate", DEFAULT), surrogate.get("outside", "extend"),
                            surrogate.get("selection_sigma3", ()))
        from .dem.model import DemSpecimen

        if isinstance(packing, dict):
            from .dem.generate import make_packing

            packing = make_packing(**packing, modulus=modulus, poisson=poisson, friction=friction)
        dem = DemSpecimen(packing, modulus, poisson, friction, settings=servo)
        if surrogate is None:
            return dem
        from .dem.hybrid import DemWithSurrogate, calibrate

        try:
            return DemWithSurrogate(dem, calibrate(dem, **surrogate))
        except BaseException:
            dem.close()
            raise
    if model == "hypothesis":
        from .deformation_hypothesis import DeformationHypothesis

        if K1 is None:
            raise InputError("K1", None, "a number (the hypothesis constant K1 [-])")
        return DeformationHypothesis(K1, K2, K3)
    if model == "particulate":
        from .contact import Material
        from .models import make_model

        for name, value in (("modulus", modulus), ("poisson", poisson), ("friction", friction)):
            if value is None:
                raise InputError(name, None, "a number (or an array of parameter sets)")
        return make_model(array, formulation, Material(modulus, poisson, friction, radius), tangential)
    raise InputError("model", model, "one of " + ", ".join(MODELS))
