"""virtual_lab.reduction: the one reduction pipeline for real (digitised) and synthetic records.

From oscillograph traces to dynamic stress-strain curves, resilient and secant moduli, M_z,
permanent strain, volume, unit weight and saturation histories, moduli against σ3 with the
constants of Eq 1.1 and of the universal model, and the AASHTO T 307 summary.  It imports
only ``virtual_lab.records`` (plus numpy, scipy, pandas; matplotlib inside the plotting
functions) — never the rig, the hardware or the specimen (a test enforces this) — so it reduces
a digitised 1966 record and a synthetic one by the same code.  docs/reduction.md describes
every step, its equations, flags and inputs.

- :func:`reduce_record` (a Record, options by keyword), :func:`reduce_file` -> :class:`Reduction`
  (DataFrames, ``to_pandas()``, ``plot()``); :func:`reduce_record_file` writes a run file's
  reduction into a report folder
- :class:`ReductionConfig`, :class:`MaterialProperties` (inputs; the cell calibration and the
  compliance, :class:`CellCalibration` and :class:`CellCompliance`, are data of
  ``virtual_lab.records``, read from the record's operator sheet)
- :func:`fit_compliance` (fits, at the bottom), :func:`compliance_from_record`,
  :func:`read_compliance_file` (the calibration-from-record workflow, above the pipeline)
- :func:`compare_with_truth` (synthetic records: truth and relative errors)
- one cycle: :func:`run_stages` over the stages of :mod:`.stages` (a typed
  :class:`~.cycle_state.CycleState`; :class:`CycleNotReduced` caught in one place),
  :func:`reduce_cycle`; step functions: :mod:`.signals`, :mod:`.calibration`, :mod:`.stresses`,
  :mod:`.quantities`, :mod:`.resolution`, :mod:`.state`, :mod:`.fits`; plots: :mod:`.plotting`;
  files: :mod:`.output`.  The command line is ``virtual_lab.cli.reduction``.
"""

from virtual_lab.records import CellCalibration, CellCompliance

from .calibration_record import compliance_from_record, read_compliance_file
from .compliance import fit_compliance
from .config import GS_REPORT, PA, MaterialProperties, ReductionConfig
from .cycle import reduce_cycle, run_stages
from .cycle_state import FATAL_KINDS, CycleNotReduced
from .fits import HypothesisFit, UniversalFit, fit_hypothesis, fit_universal, modulus_levels, t307_summary
from .pipeline import reduce_file, reduce_record
from .result import CURVE_COLUMNS, CYCLE_COLUMNS, Reduction
from .truth import TruthComparison, compare_with_truth
from .output import reduce_record_file

__all__ = [
    "reduce_record", "reduce_file", "reduce_record_file", "Reduction", "ReductionConfig", "CellCalibration", "MaterialProperties",
    "CellCompliance", "fit_compliance", "compliance_from_record", "read_compliance_file",
    "compare_with_truth", "TruthComparison", "reduce_cycle", "run_stages", "CycleNotReduced", "fit_hypothesis",
    "fit_universal",
    "modulus_levels", "t307_summary", "HypothesisFit", "UniversalFit",
    "CYCLE_COLUMNS", "CURVE_COLUMNS", "FATAL_KINDS", "GS_REPORT", "PA",
]
