"""virtual_lab — a virtual repetitive-load triaxial laboratory (TTI Research Report 99-1, 1966).

SI units inside the code; US customary (psi, in, lb) for display.  The public Python API
(docs/api.md), every value an SI number or a quantity with its unit (``"30 psi"``, a pint
Quantity):

=====================  ======================================================================
``Specimen``           a virtual specimen (regular array of spheres, or ``Specimen.hypothesis``)
                       with ``triaxial``, ``one_dimensional``, ``proportional``, ``path``
``StressStrainCurve``  what those return: ``to_pandas()``, ``plot()``, events as attributes
``contact``            one Hertz–Mindlin contact along force points → ``ContactResponse``
``Rig``                the modelled rig around a specimen (``Rig.from_file(path, specimen, sigma3)``)
``run_protocol``       replay a protocol on a rig, write the run file → ``RunSummary``
``read_record``        read a run file → ``Record``
``reduce``             the reduction of a record or run file → ``Reduction``
``InputError``         what invalid input raises (field, value, allowed)
``Event``              a physical event (sliding onset, collapse, ...)
=====================  ======================================================================

The names are loaded on first use (PEP 562), so ``import virtual_lab`` imports neither numpy
nor any other dependency.
"""

from __future__ import annotations

import importlib

from .version import __version__  # noqa: F401  (re-exported)

#: public name -> module that defines it (imported on first access)
_EXPORTS = {
    "Specimen": "virtual_lab.specimen.specimen",
    "contact": "virtual_lab.specimen.specimen",
    "StressStrainCurve": "virtual_lab.specimen.results",
    "ContactResponse": "virtual_lab.specimen.results",
    "Rig": "virtual_lab.api.rig",
    "run_protocol": "virtual_lab.api.runs",
    "read_record": "virtual_lab.api.runs",
    "reduce": "virtual_lab.api.runs",
    "InputError": "virtual_lab.errors",
    "Event": "virtual_lab.events",
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'virtual_lab' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later accesses skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
