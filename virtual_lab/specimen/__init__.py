"""virtual_lab.specimen: the particulate specimen and every other specimen model.

- :mod:`.contact`  -- Hertz and Mindlin–Deresiewicz contact laws (functions and state objects)
- :mod:`.arrays`   -- the lattices as data;  :mod:`.models` -- the two formulations
- :mod:`.deformation_hypothesis` -- the Eq 1.1 specimen
- :mod:`.base`     -- the :class:`SpecimenModel` protocol;  :mod:`.factory` -- :func:`make_specimen`
- :mod:`.drivers`  -- triaxial, one-dimensional, proportional, arbitrary stress paths
- :mod:`.specimen` -- :class:`Specimen` and :func:`contact` of the Python API, with the result
  objects of :mod:`.results` (:class:`StressStrainCurve`, :class:`ContactResponse`)

The names below are loaded on first use (PEP 562): importing one submodule does not load the
others.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "Specimen": ".specimen",
    "contact": ".specimen",
    "StressStrainCurve": ".results",
    "ContactResponse": ".results",
    "make_specimen": ".factory",
    "MODELS": ".factory",
    "SpecimenModel": ".base",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'virtual_lab.specimen' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
