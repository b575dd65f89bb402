"""``virtual_lab.Rig``: the rig of :mod:`virtual_lab.rig.rig` as the Python API builds it.

It is that class (a subclass adding nothing to its behaviour): the constructor and
:meth:`Rig.from_file` also take a rig file path for the specification, a
``virtual_lab.Specimen`` for the specimen (the rig receives ``specimen.new_model()``, its own
copy of the model, so curves computed on the specimen later do not disturb the rig's state)
and a quantity with its unit for σ3.  Every other method is the rig package's, in SI.
"""

from __future__ import annotations

import inspect
import os

from ..errors import InputError
from ..rig.rig import Rig as InstrumentRig
from ..rig.rigfile import RigSpec, load_rig
from ..specimen.base import SpecimenModel
from ..units import to_si
from .paths import api_names, resolve


def rig_spec(rig) -> RigSpec:
    """A rig specification from a rig file path (:func:`~.paths.resolve`), a ``RigSpec`` or a
    rig (its ``spec``)."""
    if isinstance(rig, RigSpec):
        return rig
    if isinstance(rig, InstrumentRig):
        return rig.spec
    if isinstance(rig, (str, os.PathLike)):
        with api_names():
            return load_rig(resolve(rig))
    raise InputError("rig", type(rig).__name__, "a rig file path, a RigSpec or a Rig")


def specimen_model(specimen):
    """The specimen model a rig runs: ``specimen.new_model()`` for a ``virtual_lab.Specimen``,
    the object itself for a :class:`~virtual_lab.specimen.base.SpecimenModel`."""
    new_model = getattr(specimen, "new_model", None)
    if callable(new_model):
        return new_model()
    if isinstance(specimen, SpecimenModel):
        return specimen
    raise InputError("specimen", type(specimen).__name__, "a virtual_lab.Specimen or a SpecimenModel")


def _base_options(options: dict) -> dict:
    """The keyword options of the rig package's constructor; any other keyword is refused."""
    accepted = [name for name, p in inspect.signature(InstrumentRig.__init__).parameters.items()
                if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and name not in ("self", "spec", "specimen",
                                                                                       "sigma3", "seed")]
    for name, value in options.items():
        if name not in accepted:
            raise InputError(name, value, "a keyword of Rig: " + ", ".join(["seed", *accepted]))
    return options


class Rig(InstrumentRig):
    """The modelled 1966 rig around a specimen (P = 1 parameter set; DESIGN.md "Data flow").

    spec     : the rig specification: a rig file path (``"rigs/tti-1966.toml"``; relative paths
               are looked for in the working directory, then in the source checkout), a
               ``RigSpec`` or another rig
    specimen : a ``virtual_lab.Specimen`` (the rig gets ``specimen.new_model()``) or a
               specimen model; it must follow unloading (not the published formulation)
    sigma3   : confining pressure [Pa] (a number, a text such as ``"30 psi"`` or a pint Quantity)
    seed     : integer >= 0 seeding every noise source [-]
    options  : further keywords of :class:`virtual_lab.rig.rig.Rig` (an unknown one raises
               InputError naming it)

    The methods (``record_cycle(deviator)``, ``advance``, ``set_confining``, ...) are those of
    :class:`virtual_lab.rig.rig.Rig` and take SI values [Pa], [s].
    """

    def __init__(self, spec, specimen, sigma3, seed: int = 0, **options):
        super().__init__(rig_spec(spec), specimen_model(specimen), to_si(sigma3, "stress", "sigma3"), seed=seed,
                         **_base_options(options))

    @classmethod
    def from_file(cls, path, specimen, sigma3, seed: int = 0, **options) -> "Rig":
        """The rig of the rig file ``path`` around ``specimen`` at the confining pressure
        ``sigma3`` [Pa] with noise seed ``seed`` [-]; ``options`` are further keywords of the
        rig package's constructor (parameters as for :class:`Rig`)."""
        return cls(path, specimen, sigma3, seed, **options)
