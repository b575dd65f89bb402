"""One recorded cycle: traces → pulse → load and deflection → stresses, strains, moduli.

:func:`run_stages` runs the stages of :mod:`.stages` (step 1–12 of docs/reduction.md) over one
:class:`~.cycle_state.CycleState`; a stage that cannot go on raises
:class:`~.cycle_state.CycleNotReduced`, caught here, in one place: the cycle gets the flag, its
values stay NaN, and the record's other cycles go on.  :func:`reduce_cycle` is the same for a
cycle given as loose arrays.

Flags (``"<kind>:<channel>: cycle i (repetition r): detail"``):

fatal      ``not_reduced`` (the record flags the channel missing, off the paper, or bad time),
           ``missing_channel``, ``bad_data`` (a trace missing, or unreadable inside the pulse),
           ``trace_off_paper`` (flagged by the record, or samples outside the paper),
           ``bad_units`` (paper positions beyond 1 m, a cycle longer than 600 s),
           ``no_pulse``, ``no_rest``, ``no_confining_pressure``
warning    ``ambiguous_pulse`` (every excursion looks like the shunt step), ``no_shunt_step``,
           ``shunt_mismatch`` (|r − 1| > tolerance), ``bad_shunt`` (a negative
           step), ``no_resilient_strain`` (ε_r <= 0: moduli not computed), ``low_resolution``
           (the reading resolution alone can move M_r by more than ``resolution_tolerance``:
           the pulse spans too few reading steps; :func:`.resolution.resolution_bound`)

The quantities of a cycle are defined in :mod:`.quantities`.
"""

from __future__ import annotations

from typing import Callable, Sequence

from virtual_lab.records import CellCalibration, CellCompliance

from .config import ReductionConfig
from .cycle_state import ChannelCal, CycleNotReduced, CycleOutcome, CycleSetup, CycleState
from .stages import STAGES

Stage = Callable[[CycleState, CycleSetup], None]


def run_stages(cycle: CycleState, setup: CycleSetup, stages: Sequence[Stage] = STAGES) -> CycleOutcome:
    """Run ``stages`` over ``cycle``; the one place where a cycle that cannot be reduced is caught
    and flagged.  Never raises for bad data in the cycle: the flags say what is wrong."""
    try:
        for stage in stages:
            stage(cycle, setup)
    except CycleNotReduced as exc:
        return CycleOutcome(flags=cycle.flags + [exc.flag(cycle.where)])
    return CycleOutcome(values=cycle.values, curve=cycle.curve, flags=cycle.flags, reduced=True)


def reduce_cycle(time, load_trace, deflection_trace, *, load: ChannelCal, deflection: ChannelCal,
                 sigma3: float | None, cell: CellCalibration, compliance: CellCompliance, area: float,
                 strain_height: float, config: ReductionConfig, where: str = "cycle",
                 record_flags=()) -> CycleOutcome:
    """Reduce one cycle given as arrays (the steps of docs/reduction.md).

    time [s]; load_trace, deflection_trace [m of paper] (None: missing); sigma3 [Pa]; area [m^2]
    (V/H at the cycle); strain_height [m] (H_ref of Eq S3); ``where`` names the cycle in flags.
    The keyword form of ``run_stages(CycleState(...), CycleSetup(...))``.
    """
    setup = CycleSetup(load, deflection, cell, compliance, config)
    cycle = CycleState(time, load_trace, deflection_trace, sigma3, area, strain_height, where, tuple(record_flags))
    return run_stages(cycle, setup)
