"""virtual_lab.reduction: the one reduction pipeline for real (digitised) and synthetic records.

From oscillograph traces to dynamic stress-strain curves, resilient and secant moduli, M_z,
permanent strain, volume, unit weight and saturation histories, moduli against σ3 with the
constants of Eq 1.1 and of the universal model, and the AASHTO T 307 summary.  It imports
only ``virtual_lab.records`` (plus numpy, scipy, pandas; matplotlib inside the plotting
functions) — never the rig, the hardware or the specimen (a test enforces this) — so it reduces
a digitised 1966 record and a synthetic one by the same code.  docs/reduction.md describes
every step, its equations, flags and inputs.

- :func:`reduce_record`, :func:`reduce_file` -> :class:`Reduction` (DataFrames);
  :func:`reduce_record_file` writes a run file's reduction into a report folder
- :class:`ReductionConfig`, :class:`CellCalibration`, :class:`MaterialProperties` (inputs)
- :class:`CellCompliance`, :func:`fit_compliance`, :func:`compliance_from_record`,
  :func:`read_compliance_file` (static cell calibration)
- :func:`compare_with_truth` (synthetic records: truth and relative errors)
- step functions: :mod:`.signals`, :mod:`.calibration`, :mod:`.stresses`, :mod:`.state`,
  :mod:`.cycle`, :mod:`.fits`; plots: :mod:`.plotting`; files: :mod:`.output`; command line: :mod:`.cli`
"""

from virtual_lab.records import CellCalibration, CellCompliance

from .calibration_record import compliance_from_record, read_compliance_file
from .compliance import fit_compliance
from .config import GS_REPORT, PA, MaterialProperties, ReductionConfig
from .cycle import FATAL_KINDS, reduce_cycle
from .fits import HypothesisFit, UniversalFit, fit_hypothesis, fit_universal, modulus_levels, t307_summary
from .pipeline import CURVE_COLUMNS, CYCLE_COLUMNS, Reduction, reduce_file, reduce_record
from .truth import TruthComparison, compare_with_truth
from .output import reduce_record_file

__all__ = [
    "reduce_record", "reduce_file", "reduce_record_file", "Reduction", "ReductionConfig", "CellCalibration", "MaterialProperties",
    "CellCompliance", "fit_compliance", "compliance_from_record", "read_compliance_file",
    "compare_with_truth", "TruthComparison", "reduce_cycle", "fit_hypothesis", "fit_universal",
    "modulus_levels", "t307_summary", "HypothesisFit", "UniversalFit",
    "CYCLE_COLUMNS", "CURVE_COLUMNS", "FATAL_KINDS", "GS_REPORT", "PA",
]
