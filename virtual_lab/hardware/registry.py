"""The one registry of the rig's components and their versions (DESIGN.md "Scenes and fidelity").

Each component module declares its versions as a mapping version name -> class or builder, called
with the component's parameter dataclass (``None``: its defaults); every version of a component
has the same interface, and every component has an ``"ideal"`` (null) version, so a study can
switch one error source on at a time.  The rig builds its components from here in one loop, the
rig-file validator accepts exactly these names in its ``[fidelity]`` table, and the studies read
the versions from here.

==============  ==========================================  =================================
component       versions                                    module
==============  ==========================================  =================================
timer           full (switch jitter), ideal                 :mod:`.timer` (``CamTimer``)
valve           full (dead time, ramps), ideal              :mod:`.timer` (``SolenoidValve``)
hydraulics      full (the ram ODE), ideal (servo)           :mod:`.hydraulics`
cell            full (friction, uplift, compliance), ideal  :mod:`.triaxial_cell`
load_cell       full (exact bridge), linear, ideal          :mod:`.load_cell`
deflection      full (exact bridge), ideal                  :mod:`.deflection`
balance         full (regulation, drift, balance), ideal    :mod:`.bridge_balance`
galvanometer    full (2nd order), static (gain), ideal      :mod:`.galvanometer`
visicorder      full (bounded paper), ideal (unbounded)     :mod:`.visicorder`
reader          full (resolution, scatter), ideal           :mod:`.reader`
burette         full (graduations, reader error), ideal     :mod:`.burette`
==============  ==========================================  =================================

A new component: a module here with its parameter dataclass (``UNITS``, ``RANGES``) and its
``VERSIONS``, one line below, its table in ``virtual_lab.rig.rigfile.SCHEMA``; a new version of a
component: one entry in its module's ``VERSIONS``.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Callable, Mapping

from ..errors import InputError
from . import bridge_balance, burette, deflection, galvanometer, hydraulics, load_cell, reader, timer, triaxial_cell
from . import visicorder

#: component -> {version: class or builder}, in the order of the instrument chain
COMPONENTS: Mapping[str, Mapping[str, Callable[..., Any]]] = MappingProxyType({
    "timer": timer.TIMER_VERSIONS,
    "valve": timer.VALVE_VERSIONS,
    "hydraulics": hydraulics.VERSIONS,
    "cell": triaxial_cell.VERSIONS,
    "load_cell": load_cell.VERSIONS,
    "deflection": deflection.VERSIONS,
    "balance": bridge_balance.VERSIONS,
    "galvanometer": galvanometer.VERSIONS,
    "visicorder": visicorder.VERSIONS,
    "reader": reader.VERSIONS,
    "burette": burette.VERSIONS,
})


def versions(component: str) -> tuple[str, ...]:
    """The version names of a component (InputError ``fidelity.<component>`` if unknown)."""
    if component not in COMPONENTS:
        raise InputError(f"fidelity.{component}", component, "a component among " + ", ".join(COMPONENTS))
    return tuple(COMPONENTS[component])


def check_version(component: str, version: str) -> str:
    """``version`` if the component has it; InputError ``fidelity.<component>`` otherwise."""
    names = versions(component)
    if version not in names:
        raise InputError(f"fidelity.{component}", version, "one of " + ", ".join(names))
    return version


def build(component: str, version: str, params=None):
    """The ``version`` of ``component`` with its parameters (a parameter dataclass or None)."""
    return COMPONENTS[component][check_version(component, version)](params)
