"""The typed objects of one cycle's reduction: what the stages share, and how a stage says "no".

- :class:`ChannelCal`: what the reduction uses of a channel's descriptor.
- :class:`CycleSetup`: what is the same for every cycle of a record (channels, cell, compliance,
  config).
- :class:`CycleState`: one cycle — its inputs, then what each stage of :mod:`.stages` adds (the
  pulse, the shunt ratios, the rest windows, forces, strains, stresses, quantities, the
  resolution bound, the columns and the loading branch), and the warnings raised on the way.
- :class:`CycleNotReduced`: raised by any stage that cannot go on; :func:`.cycle.run_stages`
  catches it in one place, flags the cycle and the record's other cycles go on.
- :class:`CycleOutcome`: what the pipeline takes from a cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from virtual_lab.records import CellCalibration, CellCompliance, make_flag

from .config import ReductionConfig
from .quantities import BranchQuantities, Windows
from .resolution import ResolutionBound
from .signals import Pulse

#: flag kinds that stop a cycle from being reduced (docs/reduction.md "Flags")
FATAL_KINDS = ("not_reduced", "missing_channel", "bad_data", "trace_off_paper", "bad_units", "no_pulse", "no_rest",
               "no_confining_pressure")


@dataclass(frozen=True)
class ChannelCal:
    """What the reduction uses of a channel: name, sensitivity [m per unit], zero offset [m],
    shunt step [m] (or None), galvanometer delay [s], reading step [m] (declared, used as it is;
    None: found from each cycle's trace), and ``grid``: the pitch of the reading grid found over
    the record's healthy cycles of the channel [m] (None: none), the hypothesis each cycle's
    trace is tested against before its own grid is sought (:func:`.resolution.channel_resolution`)."""

    name: str
    sensitivity: float
    zero: float
    shunt_step: float | None
    delay: float = 0.0
    resolution: float | None = None
    grid: float | None = None


@dataclass(frozen=True)
class CycleSetup:
    """What every cycle of a record is reduced with: the load and deflection channels, the cell
    calibration (Eq S1), the static compliance (Eq C1) and the options."""

    load: ChannelCal
    deflection: ChannelCal
    cell: CellCalibration
    compliance: CellCompliance
    config: ReductionConfig


class CycleNotReduced(Exception):
    """A stage cannot reduce this cycle: ``reason`` (one of ``FATAL_KINDS``), the ``channel`` it
    concerns and a ``detail``; :meth:`flag` is the cycle's flag."""

    def __init__(self, reason: str, channel: str, detail: str):
        if reason not in FATAL_KINDS:
            raise ValueError(f"reason {reason!r} is not a fatal flag kind {FATAL_KINDS}")
        self.reason = reason
        self.channel = channel
        self.detail = detail
        super().__init__(f"{reason}:{channel}: {detail}")

    def flag(self, where: str) -> str:
        """The flag of the cycle named ``where`` (``"cycle 3 (repetition 650)"``)."""
        return make_flag(self.reason, self.channel, f"{where}: {self.detail}")


@dataclass(eq=False)
class CycleState:
    """One cycle through the stages.  The first block is the input; each later block is filled
    by the stage named in its comment (None before it runs).  Traces in m of paper, forces in N,
    movements in m, stresses in Pa, strains [-]."""

    time: np.ndarray
    load_trace: np.ndarray | None  # as recorded (None: missing)
    deflection_trace: np.ndarray | None
    sigma3: float | None  # [Pa]
    area: float  # V/H at the cycle [m^2]
    strain_height: float  # H_ref of Eq S3 [m]
    where: str = "cycle"  # names the cycle in its flags
    record_flags: tuple = ()
    flags: list = field(default_factory=list)  # warnings; a fatal flag ends the cycle
    # check_traces, sampling, correct_delay
    t: np.ndarray | None = None
    x_load: np.ndarray | None = None  # working traces (delay-corrected when asked)
    x_deflection: np.ndarray | None = None
    n: int = 0
    dt: float = 0.0
    settle: int = 0  # samples
    weights: np.ndarray | None = None  # time each sample stands for [s]; None: uniform sampling
    # find_pulse
    pulse: Pulse | None = None
    # measure_shunt
    shunt_ratios: dict = field(default_factory=dict)  # channel -> measured/calibrated step (NaN: none)
    shunt_steps: dict = field(default_factory=dict)  # channel -> signals.Step
    # find_rest
    load_windows: Windows | None = None  # rest samples where the load trace is readable
    deflection_windows: Windows | None = None  # ... where both traces are (ε needs the force)
    # scale_traces
    load_sensitivity: float = 0.0  # [m of paper per N], rescaled by the shunt when asked
    deflection_sensitivity: float = 0.0  # [m of paper per m]
    load_rest: float = 0.0  # rest level of the load trace before the pulse [m of paper]
    deflection_rest: float = 0.0
    ram_force: np.ndarray | None = None
    head_movement: np.ndarray | None = None
    # correct_piston
    deviator_force: np.ndarray | None = None
    deviator_force_rest: float = 0.0
    # correct_compliance
    cell_deflection: np.ndarray | None = None  # δ_c(F) − δ_c(F_rest)
    # strains, stresses
    strain: np.ndarray | None = None
    deviator: np.ndarray | None = None
    # moduli
    branch: BranchQuantities | None = None
    # resolution
    bound: ResolutionBound | None = None
    bound_values: dict = field(default_factory=dict)
    # collect
    values: dict = field(default_factory=dict)
    curve: dict | None = None

    def warn(self, kind: str, channel: str, detail: str) -> None:
        """Add a warning flag (the cycle is still reduced)."""
        self.flags.append(make_flag(kind, channel, f"{self.where}: {detail}"))


@dataclass
class CycleOutcome:
    """Result of one cycle: ``values`` (column -> number), the loading ``curve`` (column ->
    array, None if not reduced), ``flags`` added by the reduction, ``reduced``."""

    values: dict = field(default_factory=dict)
    curve: dict | None = None
    flags: list = field(default_factory=list)
    reduced: bool = False
