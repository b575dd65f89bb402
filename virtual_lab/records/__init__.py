"""The single record data model of virtual_lab: synthetic and digitised oscillograph records.

- :mod:`.model`     -- dataclasses: :class:`Record` (start, channels, cycles, readings, events, stop,
  truth), :class:`Channel`, :class:`Calibration`, :class:`CycleRecord`, ...
- :mod:`.hdf5`      -- :func:`write_record` (atomic), :class:`RecordWriter` (incremental, crash-safe),
  :func:`read_record`
- :mod:`.digitised` -- CSV traces + TOML calibration sheet import/export (inches and pounds <-> SI)
- :mod:`.sheet`     -- the operator's data sheet: :class:`OperatorSheet` (cell, compliance, σ3,
  soil constants) with ``to_metadata`` / ``from_metadata``, :func:`operator_sheet` (the one way
  a reader takes it from a record), :class:`SoilData` and :data:`CALICHE_GRAVEL`
- :mod:`.cell`      -- :class:`CellCalibration` (piston corrections), :class:`CellCompliance`
  (static compliance)
- :mod:`.keyed`     -- values keyed with their units in brackets (:class:`KeyedMapping`), read
  with the one unit table for parsing files (:mod:`._units`)

docs/records.md documents the data model, the HDF5 layout and the CSV/TOML formats. This package
imports only numpy, h5py, pandas and the standard library (plus ``virtual_lab.errors`` and
``virtual_lab.events``); the reduction reads records and nothing else.
"""

from .digitised import (
    US_CUSTOMARY, CalibrationSheet, DigitisedFiles, calibration_sheet_text, export_digitised, import_digitised,
    read_calibration_sheet, write_calibration_sheet,
)
from .cell import COMPLIANCE_MODELS, CellCalibration, CellCompliance, calibration_pairs
from .errors import RecordError
from .hdf5 import FORMAT_NAME, FORMAT_VERSION, RecordWriter, atomic_path, cycle_name, read_record, write_record
from .keyed import KeyedMapping, split_key, unit_factor
from .model import (
    EXIT_STATUSES, FLAG_BAD_DATA, FLAG_MISSING_CHANNEL, QUANTITIES, SOURCES, Calibration, Channel, CycleRecord,
    Galvanometer, Reading, Record, Specimen, Start, Stop, Truth, TruthCycle, arrays_identical, make_flag, parse_flag,
)
from .sheet import CALICHE_GRAVEL, SHEET_KEY, OperatorSheet, SoilData, operator_sheet

__all__ = [
    "Record", "Start", "Specimen", "Channel", "Calibration", "Galvanometer", "CycleRecord", "Reading", "Stop",
    "Truth", "TruthCycle", "make_flag", "parse_flag", "arrays_identical",
    "SOURCES", "EXIT_STATUSES", "QUANTITIES", "FLAG_MISSING_CHANNEL", "FLAG_BAD_DATA",
    "write_record", "read_record", "RecordWriter", "atomic_path", "cycle_name", "FORMAT_NAME", "FORMAT_VERSION",
    "RecordError",
    "import_digitised", "export_digitised", "DigitisedFiles", "CalibrationSheet", "read_calibration_sheet",
    "write_calibration_sheet", "calibration_sheet_text", "US_CUSTOMARY",
    "OperatorSheet", "operator_sheet", "SHEET_KEY", "SoilData", "CALICHE_GRAVEL",
    "CellCalibration", "CellCompliance", "COMPLIANCE_MODELS", "calibration_pairs",
    "KeyedMapping", "split_key", "unit_factor",
]
