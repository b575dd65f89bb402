"""``virtual_lab.run_protocol``, ``virtual_lab.read_record`` and ``virtual_lab.reduce``.

Thin wrappers: the protocol engine (:func:`virtual_lab.protocols.engine.run_protocol`), the
record reader (:func:`virtual_lab.records.read_record`) and the reduction pipeline
(:func:`virtual_lab.reduction.pipeline.reduce_record` with :class:`ReductionConfig` options
as keywords).  Each imports what it wraps when called: reducing a record never loads the rig.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from ..errors import InputError
from ..units import to_si
from .paths import api_names, resolve

DEFAULT_RIG = "rigs/tti-1966.toml"

#: unit kind of each ReductionConfig option that carries a physical value (the rest pass as given)
REDUCTION_KINDS = {
    "sigma3": "stress", "rest_ram_force": "force", "settle": "time", "pulse_window": "time",
    "shunt_window": "time", "paper_width": "length", "reading_resolution": "length",
    "failure_strain": "strain",
}


def run_protocol(protocol, rig=DEFAULT_RIG, out=None, *, seed: int = 0, fidelity: str = "auto", report=None,
                 resume: bool = False, overwrite: bool = False, quiet: bool = True, progress=None,
                 on_publish=None):
    """Replay a protocol on a rig and write the run file; returns the engine's ``RunSummary``
    (``path``, ``exit_status``, ``repetitions``, ``simulated_time`` [s], ``recorded``,
    ``readings``, ``rows`` of the recorded cycles with stresses in psi and strains in %,
    ``events`` with SI values).

    protocol  : a protocol file path (``"protocols/tti_1966_repetitive.protocol"``) or a parsed
                ``virtual_lab.protocols.parser.Protocol``
    rig       : a rig file path (default ``"rigs/tti-1966.toml"``), a ``RigSpec`` or a rig
                (its specification; the protocol's ``specimen`` line gives the specimen)
    out       : the run file (HDF5) to write; default ``out/<protocol name>.h5``
    seed      : integer >= 0 seeding every noise source [-]
    fidelity  : ``"auto"`` (model only what each cycle needs) or ``"full"``
    report    : a folder for the report (tables, plots), or None for none
    resume    : continue an interrupted run file;  overwrite : replace an existing ``out`` (once the
                new run has finished; until then the old file stays and the new one is written to
                ``<stem>.partial.h5``)
    quiet     : no progress bar;  progress : None or ``callable(repetitions, simulated_time [s])``
    on_publish: None or ``callable(path, n_cycles)`` after every publish of the run file (to watch
                a run: ``read_record(path)`` then reads back ``n_cycles`` recorded cycles, from the
                file and its journal ``<path>.journal`` while the run goes on)

    Relative rig and protocol paths are looked for in the working directory, then in the
    source checkout (the shipped ``rigs/`` and ``protocols/``).
    """
    from ..protocols.engine import run_protocol as engine_run
    from ..protocols.parser import Protocol, load_protocol
    from .rig import rig_spec

    with api_names():
        proto = protocol if isinstance(protocol, Protocol) else load_protocol(_path("protocol", protocol, shipped=True))
        spec = rig_spec(rig)
        out = Path(out) if out is not None else Path("out") / f"{proto.name}.h5"
        if overwrite and resume:
            raise InputError("overwrite", True, "not together with resume=True")
        summary = engine_run(proto, spec, out, seed=seed, fidelity=fidelity, resume=resume, overwrite=overwrite,
                             quiet=quiet, progress=progress, on_publish=on_publish)
    if report is not None:
        from ..report import write_report

        write_report(out, Path(report))  # after the engine has closed the run file
    return summary


def _path(field: str, value, shipped: bool = False) -> Path:
    """A file path; with ``shipped``, a relative one missing here may be a shipped file."""
    if not isinstance(value, (str, os.PathLike)):
        raise InputError(field, type(value).__name__, "a file path")
    return resolve(value) if shipped else Path(value)


def read_record(path):
    """The record in the file ``path`` (HDF5 run file): a ``virtual_lab.records.Record`` whose
    values are SI — traces in metres of paper against time [s], calibrations in [N/m], [m/m],
    stresses [Pa], readings in [m] and [m^3] (``virtual_lab.records.read_record``; docs/records.md)."""
    from ..records import read_record as read

    return read(_path("path", path))


def reduce(record, *, config=None, **options):
    """Reduce a record (a ``Record`` or a run-file path) with the one reduction pipeline;
    returns the ``virtual_lab.reduction.Reduction`` (DataFrames with units in the column names:
    ``cycles``, ``curves``, ``history``, ``levels``, ``sequences``; fits and notes).

    config  : a ``ReductionConfig`` to start from (default: its defaults)
    options : any ``ReductionConfig`` field as a keyword (docs/reduction.md), e.g.
              ``sigma3="30 psi"`` [Pa], ``rest_ram_force`` [N], ``settle`` [s],
              ``pulse_window``/``shunt_window`` (t0, t1) [s], ``paper_width`` [m],
              ``reading_resolution`` [m], ``failure_strain`` [-], ``shunt="rescale"``;
              physical values as SI numbers or quantities with units.  An unknown keyword
              raises InputError naming it.
    """
    from ..records import Record
    from ..reduction.config import ReductionConfig
    from ..reduction.pipeline import reduce_record

    fields = [f.name for f in dataclasses.fields(ReductionConfig)]
    for name, value in options.items():
        if name not in fields:
            raise InputError(name, value, "a ReductionConfig option: " + ", ".join(fields))
    if config is not None and not isinstance(config, ReductionConfig):
        raise InputError("config", type(config).__name__, "a virtual_lab.reduction.ReductionConfig or None")
    converted = {name: _reduction_value(name, value) for name, value in options.items()}
    try:
        cfg = dataclasses.replace(config, **converted) if config is not None else ReductionConfig(**converted)
    except InputError as exc:  # ReductionConfig blames "config.<option>": the keyword here
        raise InputError(exc.field.removeprefix("config."), exc.value, exc.allowed) from None
    if isinstance(record, Record):
        return reduce_record(record, cfg)
    path = _path("record", record)
    return reduce_record(read_record(path), cfg, source=str(path))


def _reduction_value(name: str, value):
    """An option in SI: numbers, pairs (windows), lists (σ3 per cycle) or {label: value}."""
    kind = REDUCTION_KINDS.get(name)
    if kind is None or value is None:
        return value
    if isinstance(value, dict):
        return {key: to_si(v, kind, f"{name}[{key!r}]") for key, v in value.items()}
    si = to_si(value, kind, name)
    if name in ("pulse_window", "shunt_window"):
        return tuple(float(t) for t in si) if getattr(si, "ndim", 0) == 1 else si
    return si.tolist() if hasattr(si, "tolist") else si
