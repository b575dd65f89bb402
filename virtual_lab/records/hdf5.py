"""HDF5 form of a record: atomic whole-file writes, an incremental crash-safe writer, a reader.

Layout (format ``virtual_lab.record`` version 1.0; docs/records.md is the reference)::

    /                      attrs format, format_version, n_cycles, writer, journal (journal mode)
    /start                 attrs source, rig_text, protocol_text, seed, metadata_json
    /start/software_versions, /start/fidelity   attrs name -> str
    /start/specimen        attrs height, diameter, dry_mass, description
    /channels/<name>       attrs quantity, quantity_units, units, description
    /channels/<name>/calibration, /channels/<name>/galvanometer   attrs
    /cycles/<000000>       attrs repetition, label, flags; datasets time, timing_lines
    /cycles/<000000>/traces/<name>
    /readings/<column>     repetition, label, burette_water, burette_air, dial_height
    /events/<column>       kind, time, step, detail, values_json
    /stop                  attrs exit_status, reason (absent: the run did not finish)
    /truth                 attrs metadata_json (synthetic records only)
    /truth/cycles/<000000>/<field>   force, sigma1, sigma3, eps1, eps3, head_movement

Every dataset has a ``units`` attribute and every numeric attribute ``x`` a sibling ``x_units``
(SI, pint-parsable, "" for dimensionless). Numeric datasets are chunked with Fletcher-32 checksums
and NaN fill values, and the HDF5 1.10 formats checksum the metadata, so a corrupted block is
detected on reading instead of returning wrong numbers (free text, in the global heap, is only
checked for valid UTF-8).

Crash safety: a record file on disk is only ever replaced whole, by ``os.replace`` of a complete,
closed (and fsynced) temporary file ``<name>.tmp-<pid>-<random>`` in the same directory. The
incremental :class:`RecordWriter` publishes each snapshot the same way: it keeps a copy of the
record file in memory (HDF5's core driver, no backing store), appends the new cycles there, and
writes that copy's image whole to a temporary file, fsyncs it and renames it over the published
file; a published file is never modified in place. A reader therefore sees either the previous
snapshot or the next one, never a half-written file, whatever moment the writing process is killed
at (SIGKILL included). HDF5 SWMR was not used: it cannot create
new groups (one per cycle) once in SWMR mode, and a killed SWMR writer leaves the file marked as
open, needing ``h5clear`` before it can be read.

References
----------
HDF5 User Guide, "Datasets: filters" (Fletcher-32) and "File locking"; rename(2) (atomic replace).
"""

from __future__ import annotations

import json
import math
import os
import secrets
import shutil
import time
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping

import h5py
import numpy as np

from ..version import __version__ as _VL_VERSION
from virtual_lab.errors import InputError
from virtual_lab.events import Event

from .errors import RecordError
from .journal import (
    JournalContentError, JournalCycle, JournalWriter, batch_entry, journal_id, journal_path, merge, read_journal,
)
from .model import (
    FLAG_BAD_DATA, FLAG_MISSING_CHANNEL, QUANTITIES, Calibration, Channel, CycleRecord, Galvanometer,
    Reading, Record, Specimen, Start, Stop, Truth, TruthCycle, check_cycle, check_truth_cycle,
    make_flag, parse_flag, to_json,
)

FORMAT_NAME = "virtual_lab.record"
FORMAT_VERSION = "1.0"
#: HDF5 file-format bounds: objects readable by HDF5 >= 1.10 (and h5py built on it). The 1.10
#: formats are needed for checksummed chunk indexes: with the 1.8 ones (v1 B-trees, no checksum)
#: a damaged index silently reads as fill values.
LIBVER = ("v110", "v110")
#: Samples per chunk of a cycle array (a chunk is the unit of the Fletcher-32 checksum).
CHUNK = 65536
#: Rows per chunk of the appendable readings and events columns.
TABLE_CHUNK = 256
#: Stands for ``Event.step is None`` in ``/events/step``.
NO_STEP = np.iinfo(np.int64).min

_STR = h5py.string_dtype("utf-8")
READING_COLUMNS: dict[str, tuple[Any, str]] = {
    "repetition": (np.int64, ""), "label": (_STR, ""), "burette_water": (np.float64, "m^3"),
    "burette_air": (np.float64, "m^3"), "dial_height": (np.float64, "m"),
}
EVENT_COLUMNS: dict[str, tuple[Any, str]] = {
    "kind": (_STR, ""), "time": (np.float64, "s"), "step": (np.int64, ""), "detail": (_STR, ""),
    "values_json": (_STR, ""),
}


#: default :class:`RecordWriter` ``fsync_interval`` [s]: a snapshot is flushed to disk at most
#: this long after the last flushed one (see :class:`RecordWriter`, "Durability")
FSYNC_INTERVAL = 2.0
#: default :class:`RecordWriter` ``snapshot_interval`` [s] in journal mode: the HDF5 file is
#: replaced whole at most this often (and at the close); the journal holds every publish between
SNAPSHOT_INTERVAL = 1.0
#: the root attribute naming the journal of a file written in journal mode
JOURNAL_ATTR = "journal"


def cycle_name(index: int) -> str:
    """HDF5 group name of cycle ``index``: six digits, zero padded (``000123``)."""
    return f"{index:06d}"


# =========================================================================== atomic files

def _fsync_path(path: Path, directory: bool = False) -> None:
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        if directory:  # some platforms cannot open a directory; the rename is still atomic
            return
        raise
    try:
        os.fsync(fd)
    except OSError:
        if not directory:
            raise
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | os.PathLike, *, fsync: bool = True,
                copy_from: str | os.PathLike | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success publish it as ``path`` atomically.

    The temporary file ``<name>.tmp-<pid>-<random>`` (a copy of ``copy_from`` if given) is
    fsynced and renamed over ``path`` with ``os.replace`` when the block ends normally, and
    removed when it raises, leaving any existing ``path`` untouched. A process killed inside the
    block leaves ``path`` untouched and at worst a stale ``*.tmp-*`` file.
    """
    path = Path(path)
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    os.close(fd)
    try:
        if copy_from is not None:
            shutil.copyfile(copy_from, tmp)
        yield tmp
        if fsync:
            _fsync_path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    if fsync:
        _fsync_path(path.parent, directory=True)


# =========================================================================== writing

def _attr(attrs: h5py.AttributeManager, name: str, value: Any, units: str | None = None) -> None:
    """Set an attribute; numbers carry ``<name>_units``; None writes nothing."""
    if value is None:
        return
    attrs[name] = value
    if units is not None:
        attrs[f"{name}_units"] = units


#: dataset creation property lists by (shape, dtype, compression), as h5py made them for the first
#: array of that kind (chunks, Fletcher-32, NaN fill value, no time stamps): the arrays after it are
#: made with h5py's low-level calls and that same list, the same dataset for a third of the time
_DCPL: dict[tuple, Any] = {}
_UNITS_TYPES = (h5py.h5t.py_create(_STR, logical=True), h5py.h5t.py_create(_STR))


def _new_attr(objid: Any, name: bytes, data: np.ndarray, types: tuple | None = None) -> None:
    """``obj.attrs[name] = data`` on an object without that attribute, as h5py's
    ``AttributeManager.create`` does it (logical file type, native memory type, a dataspace of
    the array's shape), without its Python overhead; ``data`` already has the attribute's dtype
    (``_STR`` for text)."""
    htype, mtype = types or (h5py.h5t.py_create(data.dtype, logical=True), h5py.h5t.py_create(data.dtype))
    attr = h5py.h5a.create(objid, name, htype, h5py.h5s.create_simple(data.shape))
    try:
        attr.write(data, mtype=mtype)
    finally:
        attr.close()


def _units_attr(dsid: Any, units: str) -> None:
    """``ds.attrs["units"] = units`` on a new dataset (variable-length UTF-8 text, scalar)."""
    _new_attr(dsid, b"units", np.array(units, dtype=_STR), _UNITS_TYPES)


def _array(group: h5py.Group, name: str, data: np.ndarray, units: str, compression: str | None) -> None:
    data = np.ascontiguousarray(data)
    kwargs: dict[str, Any] = {}
    if data.size:
        key = (data.shape, data.dtype.str, compression)
        dcpl = _DCPL.get(key)
        if dcpl is not None:
            dsid = h5py.h5d.create(group.id, name.encode(), h5py.h5t.py_create(data.dtype, logical=1),
                                   h5py.h5s.create_simple(data.shape), dcpl=dcpl)
            dsid.write(h5py.h5s.ALL, h5py.h5s.ALL, data)
            _units_attr(dsid, units)
            return
        # NaN fill: data lost to a damaged chunk index reads as NaN (flagged), never as zeros
        kwargs = {"chunks": (min(data.size, CHUNK),), "fletcher32": True, "fillvalue": np.nan}
        if compression:
            kwargs["compression"] = compression
    ds = group.create_dataset(name, data=data, **kwargs)
    if data.size:
        _DCPL[key] = ds.id.get_create_plist()
    _units_attr(ds.id, units)


def _create_table(group: h5py.Group, columns: Mapping[str, tuple[Any, str]]) -> None:
    for name, (dtype, units) in columns.items():
        checksum = {} if dtype is _STR else {"fletcher32": True}
        if dtype is np.float64:
            checksum["fillvalue"] = np.nan
        ds = group.create_dataset(name, shape=(0,), maxshape=(None,), chunks=(TABLE_CHUNK,), dtype=dtype,
                                  **checksum)
        ds.attrs["units"] = units


def _append_table(group: h5py.Group, columns: Mapping[str, tuple[Any, str]], rows: Mapping[str, list],
                  open_columns: dict[str, Any] | None = None) -> None:
    """Append rows to the columns of a readings or events table (what ``ds.resize``, then
    ``ds[n:] = values`` does, through h5py's low-level calls). ``open_columns``: the columns'
    dataset identifiers kept open from one call to the next (their chunks stay in HDF5's chunk
    cache instead of being read and checksummed again), filled as needed."""
    n_new = len(next(iter(rows.values())))
    if n_new == 0:
        return
    for name, (dtype, _) in columns.items():
        dsid = open_columns.get(name) if open_columns is not None else None
        if dsid is None:
            dsid = group[name].id
            if open_columns is not None:
                open_columns[name] = dsid
        n = dsid.shape[0]
        dsid.set_extent((n + n_new,))
        space = dsid.get_space()
        space.select_hyperslab((n,), (n_new,))
        # _STR: object dtype carrying h5py's variable-length UTF-8 mark, the column's own dtype
        dsid.write(h5py.h5s.create_simple((n_new,)), space, np.array(rows[name], dtype=dtype))


def _create_layout(f: h5py.File, start: Start, channels: Mapping[str, Channel],
                   truth_metadata: Mapping[str, Any] | None) -> None:
    f.attrs["format"] = FORMAT_NAME
    f.attrs["format_version"] = FORMAT_VERSION
    _attr(f.attrs, "n_cycles", np.int64(0), "")
    f.attrs["writer"] = f"virtual_lab {_VL_VERSION}; h5py {h5py.__version__}; HDF5 {h5py.version.hdf5_version}"

    g = f.create_group("start")
    g.attrs["source"] = start.source
    g.attrs["rig_text"] = start.rig_text
    g.attrs["protocol_text"] = start.protocol_text
    _attr(g.attrs, "seed", None if start.seed is None else np.int64(start.seed), "")
    g.attrs["metadata_json"] = to_json(start.metadata)
    for name, mapping in (("software_versions", start.software_versions), ("fidelity", start.fidelity)):
        sub = g.create_group(name, track_order=True)
        for key, value in mapping.items():
            sub.attrs[key] = value
    if start.specimen is not None:
        sp = g.create_group("specimen")
        for name, units in Specimen.UNITS.items():
            _attr(sp.attrs, name, getattr(start.specimen, name), units)
        sp.attrs["description"] = start.specimen.description

    cg = f.create_group("channels", track_order=True)
    for ch in channels.values():
        g = cg.create_group(ch.name)
        g.attrs["quantity"] = ch.quantity
        g.attrs["quantity_units"] = ch.quantity_units
        g.attrs["units"] = ch.units
        g.attrs["description"] = ch.description
        cal, q = g.create_group("calibration"), ch.quantity_units
        _attr(cal.attrs, "sensitivity", ch.calibration.sensitivity, ch.sensitivity_units)
        _attr(cal.attrs, "zero_offset", ch.calibration.zero_offset, "m")
        _attr(cal.attrs, "shunt_value", ch.calibration.shunt_value, q)
        _attr(cal.attrs, "shunt_step", ch.calibration.shunt_step, "m")
        _attr(cal.attrs, "excitation", ch.calibration.excitation, "V")
        cal.attrs["note"] = ch.calibration.note
        _attr(cal.attrs, "reading_resolution", ch.calibration.reading_resolution, "m")  # None: not written
        gal = g.create_group("galvanometer")
        gal.attrs["model"] = ch.galvanometer.model
        for name, units in Galvanometer.UNITS.items():
            _attr(gal.attrs, name, getattr(ch.galvanometer, name), units)

    f.create_group("cycles")
    _create_table(f.create_group("readings"), READING_COLUMNS)
    _create_table(f.create_group("events"), EVENT_COLUMNS)
    if truth_metadata is not None:
        _create_truth(f, truth_metadata)


def _create_truth(f: h5py.File, metadata: Mapping[str, Any]) -> None:
    t = f.create_group("truth")
    t.attrs["metadata_json"] = to_json(dict(metadata))
    t.create_group("cycles")


def _write_cycle(group: h5py.Group, index: int, cycle: CycleRecord, compression: str | None) -> None:
    g = group.create_group(cycle_name(index))
    gid = g.id
    _new_attr(gid, b"repetition", np.asarray(np.int64(cycle.repetition)))
    _new_attr(gid, b"repetition_units", np.array("", dtype=_STR), _UNITS_TYPES)
    _new_attr(gid, b"label", np.array(cycle.label, dtype=_STR), _UNITS_TYPES)
    _new_attr(gid, b"flags", np.array(cycle.flags, dtype=_STR), _UNITS_TYPES)
    _array(g, "time", cycle.time, "s", compression)
    _array(g, "timing_lines", cycle.timing_lines, "s", compression)
    tg = g.create_group("traces", track_order=True)
    for name, values in cycle.traces.items():
        _array(tg, name, values, "m", compression)


def _write_truth_cycle(f: h5py.File, index: int, truth: TruthCycle, compression: str | None) -> None:
    g = f["truth/cycles"].create_group(cycle_name(index))
    for name, units in TruthCycle.UNITS.items():
        _array(g, name, getattr(truth, name), units, compression)


def _append(f: h5py.File, first: int, cycles: list[CycleRecord], truth: Mapping[int, TruthCycle],
            readings: list[Reading], events: list[Event], compression: str | None,
            open_tables: dict[str, dict[str, Any]] | None = None) -> None:
    """Append cycles (indices ``first``, ``first + 1``, ...), their truth, readings and events
    (``open_tables``: the tables' columns kept open by the caller, see :func:`_append_table`)."""
    tables = open_tables if open_tables is not None else {}
    for k, cycle in enumerate(cycles):
        _write_cycle(f["cycles"], first + k, cycle, compression)
    if truth and "truth" not in f:
        _create_truth(f, {})
    for index, tc in sorted(truth.items()):
        _write_truth_cycle(f, index, tc, compression)
    nan = float("nan")
    if readings:
        _append_table(f["readings"], READING_COLUMNS, {
            "repetition": [r.repetition for r in readings], "label": [r.label for r in readings],
            **{k: [nan if getattr(r, k) is None else getattr(r, k) for r in readings]
               for k in ("burette_water", "burette_air", "dial_height")}}, tables.setdefault("readings", {}))
    if events:
        _append_table(f["events"], EVENT_COLUMNS, {
            "kind": [e.kind for e in events],
            "time": [nan if e.time is None else float(e.time) for e in events],
            "step": [NO_STEP if e.step is None else int(e.step) for e in events],
            "detail": [e.detail for e in events],
            "values_json": [to_json(e.values) for e in events]}, tables.setdefault("events", {}))
    if cycles:
        f.attrs["n_cycles"] = np.int64(first + len(cycles))


def _write_stop(f: h5py.File, stop: Stop) -> None:
    g = f.create_group("stop")
    g.attrs["exit_status"] = stop.exit_status
    g.attrs["reason"] = stop.reason


def _check_compression(compression: str | None) -> None:
    if compression not in (None, "gzip", "lzf"):
        raise InputError("compression", compression, "None, 'gzip' or 'lzf'")


def write_record(record: Record, path: str | os.PathLike, *, compression: str | None = None,
                 fsync: bool = True) -> Path:
    """Write ``record`` to ``path`` atomically (temporary file, fsync, ``os.replace``).

    An existing file at ``path`` is replaced only once the new one is complete; if writing fails,
    it stays as it was and no temporary file is left. ``compression`` (None, "gzip" or "lzf")
    applies to the cycle and truth arrays; ``fsync=False`` skips the flushes to disk (still atomic
    for readers and against a killed process, not against a power cut). Returns the path.
    """
    _check_compression(compression)
    if not isinstance(record, Record):
        raise InputError("record", record, "a virtual_lab.records.Record")
    record.validate()
    path = Path(path)
    truth = record.truth
    with atomic_path(path, fsync=fsync) as tmp:
        with h5py.File(tmp, "w", libver=LIBVER) as f:
            _create_layout(f, record.start, record.channels, None if truth is None else truth.metadata)
            _append(f, 0, record.cycles, {} if truth is None else truth.cycles, record.readings,
                    record.events, compression)
            if record.stop is not None:
                _write_stop(f, record.stop)
    return path


def _memory_file(path: Path, source: Path | None = None) -> h5py.File:
    """An HDF5 file held in memory only (the core driver without a backing store): new, or a copy
    of the record file ``source`` (its bytes read whole; the file is not kept open, or locked)."""
    name = os.fsencode(path.with_name(f"{path.name}.memory-{os.getpid()}-{secrets.token_hex(4)}"))
    if source is None:
        return h5py.File(name, "w", driver="core", backing_store=False, libver=LIBVER)
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_fapl_core(backing_store=False)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_V110, h5py.h5f.LIBVER_V110)
    fapl.set_file_image(Path(source).read_bytes())
    return h5py.File(h5py.h5f.open(name, h5py.h5f.ACC_RDWR, fapl=fapl))


class RecordWriter:
    """Write a record cycle by cycle during a long run; the file on disk is always a valid record.

    ``RecordWriter(path, start, channels)`` publishes at once a record with no cycles. Each
    :meth:`append` adds one cycle (and optionally its truth); every ``publish_every`` cycles the
    new cycles, readings and events are published atomically (appended to the writer's copy of the
    file in memory, whose image is written whole to a temporary file, fsynced and renamed over the
    published file with ``os.replace``), so after a published append the file reads back with every
    cycle appended so far, and a process killed at any moment leaves the last published snapshot.
    ``append(..., publish=False)`` holds a cycle for the next publish (a run publishes a recorded
    cycle together with the reading taken right after it). A publish that fails leaves the
    published file as it was, and the copy in memory is read again from it.
    :meth:`add_reading` publishes at once by default (readings cannot be taken again); events wait
    for the next publish. :meth:`close` publishes the rest and the stop block; a file without a
    stop block is a run that did not finish. Used as a context manager, an exception closes the
    record as ``"failed"`` (``"aborted"`` for KeyboardInterrupt) and propagates.

    Each publish writes the whole file, so a run of N published cycles writes O(N^2) bytes in all
    (and the writer holds one copy of the file in memory); raise ``publish_every`` for runs with very
    many recorded cycles, or use the journal.

    Journal mode (``journal=True``, what ``virtual-lab run`` uses): each publish is appended, as one
    checksummed entry, to the journal ``<file>.journal`` beside the file (:mod:`.journal`), and the
    file itself is replaced whole only every ``snapshot_interval`` seconds and at the close, which
    removes the journal.  A process killed at any moment leaves the last snapshot and the journal,
    which :func:`read_record` reads as one record: every published cycle, as without the journal,
    for the cost of one ``write`` per publish instead of the whole file.  Readers other than
    virtual_lab's see the snapshot, at most ``snapshot_interval`` old.

    Parameters
    ----------
    path           : record file to create (an existing one needs ``overwrite=True``)
    start          : start block
    channels       : channel descriptors (dict name -> Channel, or a list)
    truth_metadata : if given, a ``/truth`` group with this metadata is created at once
                     (synthetic records); otherwise it is created with the first truth cycle
    publish_every  : publish after this many appended cycles (>= 1)
    compression    : None, "gzip" or "lzf" for the cycle arrays
    fsync          : flush snapshots to disk (``os.fsync`` of the file and of its folder)
    fsync_interval : with ``fsync``, flush a snapshot only if this many seconds [s] (>= 0) have
                     passed since the last flushed one; the first snapshot and the closing one
                     are always flushed; 0 flushes every snapshot.  Default
                     :data:`FSYNC_INTERVAL`.
    overwrite      : replace an existing file at ``path``
    on_publish     : None or ``callable(path, n_published)``, called after each snapshot is on
                     disk (the record created, every publish, the close) with the file and the
                     cycles in it: for a watcher of a growing file (the run command's report
                     worker reads each snapshot's new cycles, :class:`RecordCache`); in journal
                     mode after every publish, ``n_published`` the cycles of the file and its
                     journal.  It must not raise: an exception propagates from the call that
                     published
    journal        : journal mode (above)
    snapshot_interval : in journal mode, replace the file whole at most this often [s] (>= 0;
                     0: at every publish, the journal then only ever holds the last one).
                     Default :data:`SNAPSHOT_INTERVAL`
    generation     : in journal mode, the file's generation (0 for a new run; a resumed run's
                     file is the next generation of the file it continues): part of the journal's
                     id, so that the journal of the file it replaced is never read as its own
    initial        : a :class:`Record` whose cycles, truth and readings the file starts with (in
                     its first snapshot: a resumed run's file replaces the old one in one rename)

    Durability: the rename makes every snapshot whole and visible to other processes at once, so a
    *process* killed at any moment (Ctrl-C, SIGKILL, a crash) leaves the last published snapshot
    whatever the flushing.  The flush matters only when the *operating system* stops (power loss,
    kernel panic): then a snapshot renamed but not flushed may be lost, and the file is the last
    flushed snapshot or a later one — at most ``fsync_interval`` seconds of cycles are lost (ext4,
    the default Linux file system, also writes a file renamed over another before the rename
    itself, ``auto_da_alloc``).  A flush costs 5-10 ms on this machine's disk (two ``fsync``
    calls), more than the rest of a publish: flushing every snapshot was 0.6 s of the AASHTO T 307
    run's 2.6 s (docs/performance.md, "Start-up").
    """

    def __init__(self, path: str | os.PathLike, start: Start, channels: Mapping[str, Channel] | Iterable[Channel],
                 *, truth_metadata: Mapping[str, Any] | None = None, publish_every: int = 1,
                 compression: str | None = None, fsync: bool = True, fsync_interval: float | None = None,
                 overwrite: bool = False, on_publish: Callable[[Path, int], Any] | None = None,
                 journal: bool = False, snapshot_interval: float | None = None, generation: int = 0,
                 initial: Record | None = None):
        self.path = Path(path)
        if on_publish is not None and not callable(on_publish):
            raise InputError("on_publish", on_publish, "None or a callable(path, n_published)")
        self.on_publish = on_publish
        if isinstance(publish_every, bool) or not isinstance(publish_every, int) or publish_every < 1:
            raise InputError("publish_every", publish_every, "an integer >= 1")
        if fsync_interval is None:
            fsync_interval = FSYNC_INTERVAL
        if (isinstance(fsync_interval, bool) or not isinstance(fsync_interval, (int, float))
                or not math.isfinite(fsync_interval) or fsync_interval < 0):
            raise InputError("fsync_interval", fsync_interval, "[0, inf) s")
        self.fsync_interval = float(fsync_interval)
        self._last_sync = None  # time.monotonic() of the last flushed snapshot
        if snapshot_interval is None:
            snapshot_interval = SNAPSHOT_INTERVAL
        if (isinstance(snapshot_interval, bool) or not isinstance(snapshot_interval, (int, float))
                or not math.isfinite(snapshot_interval) or snapshot_interval < 0):
            raise InputError("snapshot_interval", snapshot_interval, "[0, inf) s")
        if isinstance(generation, bool) or not isinstance(generation, int) or generation < 0:
            raise InputError("generation", generation, "an integer >= 0")
        if initial is not None and not isinstance(initial, Record):
            raise InputError("initial", type(initial).__name__, "None or a Record")
        self.snapshot_interval = float(snapshot_interval)
        self._journal: JournalWriter | None = None
        self._last_snapshot = None  # time.monotonic() of the last snapshot (journal mode)
        # journal mode: published (in the journal) but not yet in the snapshot on disk
        self._held: tuple[list, dict, list, list] = ([], {}, [], [])
        self._n_readings = self._n_events = 0  # published so far
        _check_compression(compression)
        if self.path.exists() and not overwrite:
            raise InputError("path", os.fspath(self.path), "a file that does not exist yet (or overwrite=True)")
        record = Record(start, channels)  # validates start and channels
        if truth_metadata is not None:
            Truth(metadata=dict(truth_metadata))  # validates the metadata
            if start.source != "synthetic":
                raise InputError("truth_metadata", "given", f"None for a {start.source!r} record")
        self.start, self.channels = record.start, record.channels
        self.publish_every, self.compression, self.fsync = publish_every, compression, fsync
        self._n_cycles = 0
        self._n_published = 0
        self._n_snapshot = 0  # cycles in the snapshot on disk
        self._cycles: list[CycleRecord] = []
        self._truth: dict[int, TruthCycle] = {}
        self._readings: list[Reading] = []
        self._events: list[Event] = []
        self._closed = False
        self._open_tables: dict[str, dict[str, Any]] = {}  # the tables' columns, kept open in the copy
        jid = journal_id(self.start, generation) if journal else None
        if initial is not None and (initial.start != self.start or initial.channels != self.channels):
            raise InputError("initial", "another record", "a record with this start block and these channels")
        self._mem: h5py.File | None = _memory_file(self.path)
        try:
            _create_layout(self._mem, self.start, self.channels, truth_metadata)
            if initial is not None and (initial.cycles or initial.readings):
                truth = dict(initial.truth.cycles) if initial.truth is not None else {}
                if initial.truth is not None and "truth" not in self._mem:
                    _create_truth(self._mem, initial.truth.metadata)
                _append(self._mem, 0, list(initial.cycles), truth, list(initial.readings), [], self.compression,
                        self._open_tables)
                self._n_cycles = self._n_published = self._n_snapshot = len(initial.cycles)
                self._n_readings = len(initial.readings)
            # the journal of the file this one replaces: removed before the first snapshot if it
            # could pass for this file's own (a new run of generation 0 where a killed one with the
            # same start block was), after it otherwise (a resumed run's first snapshot holds that
            # journal's cycles: removed first, a kill in between would lose them)
            stale_first = initial is None
            if jid is not None:
                self._mem.attrs[JOURNAL_ATTR] = jid
                if stale_first:
                    journal_path(self.path).unlink(missing_ok=True)
            self._publish_image()
            if jid is not None:
                self._journal = JournalWriter(journal_path(self.path), jid)  # (replaces a stale one)
                self._last_snapshot = time.monotonic()
        except BaseException:
            self._drop_memory()
            raise
        if self.on_publish is not None:
            self.on_publish(self.path, self._n_published)

    @property
    def n_cycles(self) -> int:
        """Cycles appended so far."""
        return self._n_cycles

    @property
    def n_published(self) -> int:
        """Cycles in the published file."""
        return self._n_published

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise RecordError(self.path, "the RecordWriter is closed")

    def append(self, cycle: CycleRecord, truth: TruthCycle | None = None, *, publish: bool = True) -> int:
        """Append one recorded cycle (and its truth, synthetic records); returns its index.

        ``publish=False`` holds the cycle for the next publish whatever ``publish_every`` says:
        for a caller that publishes it, at once, with what comes with it (the burette reading
        taken right after it), so that the two make one snapshot.
        """
        self._check_open()
        index = self._n_cycles
        check_cycle(cycle, self.channels, f"cycles[{index}]")
        if truth is not None:
            if self.start.source != "synthetic":
                raise InputError("truth", "given", f"None for a {self.start.source!r} record")
            check_truth_cycle(truth, cycle, f"truth.cycles[{index}]")
            self._truth[index] = truth
        self._cycles.append(cycle)
        self._n_cycles += 1
        if publish and len(self._cycles) >= self.publish_every:
            self.publish()
        return index

    def add_reading(self, reading: Reading, *, publish: bool = True) -> None:
        """Add a burette / dial reading; published at once unless ``publish=False``."""
        self._check_open()
        if not isinstance(reading, Reading):
            raise InputError("reading", reading, "a Reading")
        self._readings.append(reading)
        if publish:
            self.publish()

    def add_event(self, event: Event) -> None:
        """Add an event; it is published with the next cycles (or call :meth:`publish`)."""
        self._check_open()
        Record(self.start, self.channels, events=[event])  # validates the event
        self._events.append(event)

    def add_events(self, events: Iterable[Event]) -> None:
        for event in events:
            self.add_event(event)

    @property
    def journal(self) -> Path | None:
        """The journal file (journal mode, until the close), else None."""
        return self._journal.path if self._journal is not None else None

    def publish(self, stop: Stop | None = None) -> None:
        """Publish everything added since the last publish (and ``stop``, if given) atomically."""
        self._check_open()
        if not (self._cycles or self._readings or self._events or stop is not None):
            return
        if not self.path.is_file():
            raise RecordError(self.path, "the published record disappeared while it was being written")
        if self._journal is not None:
            self._publish_journal(stop)
            return
        if self._mem is None:  # a failed publish could not reload the published snapshot
            self._mem = _memory_file(self.path, self.path)
        self._append_and_publish(self._n_published, self._cycles, self._truth, self._readings, self._events, stop)
        self._n_published += len(self._cycles)
        self._cycles, self._truth, self._readings, self._events = [], {}, [], []
        if self.on_publish is not None:
            self.on_publish(self.path, self._n_published)

    def _publish_journal(self, stop: Stop | None) -> None:
        """Journal mode: the new items as one journal entry; the snapshot when due (or ``stop``)."""
        cycles, truth, readings, events = self._cycles, self._truth, self._readings, self._events
        if cycles or readings or events or stop is not None:
            self._journal.append(batch_entry(self._n_published, cycles, truth, self._n_readings, readings,
                                             self._n_events, events, stop))
            now = time.monotonic()
            if self.fsync and stop is None and (self._last_sync is None or now - self._last_sync >= self.fsync_interval):
                self._journal.fsync()
                self._last_sync = now
            held = self._held
            held[0].extend(cycles)
            held[1].update(truth)
            held[2].extend(readings)
            held[3].extend(events)
            self._n_published += len(cycles)
            self._n_readings += len(readings)
            self._n_events += len(events)
            self._cycles, self._truth, self._readings, self._events = [], {}, [], []
        if stop is not None:
            # the close is published (in the journal, stop block included): a watcher may read
            # the whole record now, while its last snapshot is written
            if self.on_publish is not None:
                self.on_publish(self.path, self._n_published)
            self._snapshot(stop)
        elif time.monotonic() - self._last_snapshot >= self.snapshot_interval:
            self._snapshot()
        if self.on_publish is not None:
            self.on_publish(self.path, self._n_published)

    def _snapshot(self, stop: Stop | None = None) -> None:
        """Journal mode: what the journal holds beyond the snapshot on disk, appended to the copy in
        memory and published whole (with ``stop``: the last snapshot; the journal is removed)."""
        if self._mem is None:  # a failed snapshot could not reload the published one
            self._mem = _memory_file(self.path, self.path)
        cycles, truth, readings, events = self._held
        # (a failed snapshot: the journal still holds all of it)
        self._append_and_publish(self._n_snapshot, cycles, truth, readings, events, stop)
        self._n_snapshot += len(cycles)
        self._held = ([], {}, [], [])
        self._last_snapshot = time.monotonic()
        if stop is not None:
            self._journal.remove()  # the file holds everything: the journal is no longer needed
            self._journal = None
            if self.fsync:
                _fsync_path(self.path.parent, directory=True)

    def _append_and_publish(self, first: int, cycles, truth, readings, events, stop: Stop | None) -> None:
        """Append to the copy in memory (and ``stop``) and publish its image; if anything fails,
        the copy, which may hold part of it, is read again from the published file."""
        try:
            _append(self._mem, first, cycles, truth, readings, events, self.compression, self._open_tables)
            if stop is not None:
                _write_stop(self._mem, stop)
            self._publish_image(final=stop is not None)
        except BaseException:
            self._drop_memory()
            with suppress(Exception):
                self._mem = _memory_file(self.path, self.path)
            raise

    def _publish_image(self, final: bool = False) -> None:
        """Write the copy in memory, whole, as the published file (temporary file, fsync when due,
        rename)."""
        self._mem.flush()
        image = self._mem.id.get_file_image()
        now = time.monotonic()
        sync = self.fsync and (final or self._last_sync is None or self.fsync_interval == 0
                               or now - self._last_sync >= self.fsync_interval)
        with atomic_path(self.path, fsync=False) as tmp:
            fd = os.open(tmp, os.O_WRONLY)
            try:
                view = memoryview(image)
                while view:
                    view = view[os.write(fd, view):]
                if sync:
                    os.fsync(fd)
            finally:
                os.close(fd)
        if sync:
            _fsync_path(self.path.parent, directory=True)
            self._last_sync = now

    def _drop_memory(self) -> None:
        self._open_tables = {}
        mem, self._mem = self._mem, None
        if mem is not None:
            with suppress(Exception):
                mem.close()

    def close(self, exit_status: str = "success", reason: str = "") -> None:
        """Publish what is left with the stop block; the writer cannot be used afterwards."""
        stop = Stop(exit_status, reason)
        self.publish(stop)
        self._closed = True
        self._drop_memory()
        if self._journal is not None:  # (publish removed it; a writer without a journal has none)
            self._journal.close()

    def __enter__(self) -> "RecordWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._closed:
            return
        if exc_type is None:
            self.close("success")
        elif issubclass(exc_type, KeyboardInterrupt):
            self.close("aborted", "KeyboardInterrupt")
        else:
            try:
                self.close("failed", f"{exc_type.__name__}: {exc}")
            except Exception:  # keep the original exception; the last snapshot stays readable
                self._closed = True
                self._drop_memory()
                if self._journal is not None:  # kept: with the snapshot it is the record
                    self._journal.close()


def journal_generation(path: str | os.PathLike) -> int:
    """The generation of a run file written in journal mode (its ``journal`` attribute, see
    :func:`.journal.journal_id`); -1 for a file written without a journal, or unreadable."""
    try:
        with h5py.File(path, "r") as f:
            jid = f.attrs.get(JOURNAL_ATTR)
        if isinstance(jid, bytes):
            jid = jid.decode("utf-8")
        return int(str(jid).split(":", 1)[0]) if jid is not None else -1
    except (OSError, ValueError, TypeError):
        return -1


# =========================================================================== reading

def _is_utf8(text: str) -> bool:
    """False for text h5py decoded from invalid UTF-8 (lone surrogates): a damaged string heap."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _open(parent: h5py.Group, name: str) -> tuple[Any, str]:
    """``(object, "")``, ``(None, "absent")`` or ``(None, problem)`` for a damaged object.

    ``h5py.Group.get`` returns None both for an absent link and for an object whose header fails
    its checksum; a damaged object must not pass for an absent optional one (a missing stop block
    would make a finished run look unfinished).
    """
    try:
        if name not in parent:
            return None, "absent"
        return parent[name], ""
    except (KeyError, OSError, ValueError, RuntimeError) as exc:
        return None, f"cannot be opened, the file is damaged ({type(exc).__name__}: {exc})"


def _healthy_array(gid: Any, name: str, units: str) -> np.ndarray | None:
    """What :meth:`_Reader.dataset` reads from a 1-D numeric dataset with the right ``units``
    attribute, through h5py's low-level calls (the same values: the stored array as float64); None
    for anything else (absent, damaged, another shape, type or units), which the reader's
    high-level path then reports."""
    try:
        dsid = h5py.h5d.open(gid, name.encode())
        attr = h5py.h5a.open(dsid, b"units")
        stored = np.zeros(attr.shape, dtype=attr.dtype)
        attr.read(stored, mtype=h5py.h5t.py_create(attr.dtype))
        stored = stored[()]
        if isinstance(stored, bytes):
            stored = stored.decode("utf-8")
        dtype = dsid.dtype
        if stored != units or len(dsid.shape) != 1 or dtype.kind not in "fiu":
            return None
        data = np.empty(dsid.shape, dtype=dtype)
        dsid.read(h5py.h5s.ALL, h5py.h5s.ALL, data)
    except Exception:  # noqa: BLE001 -- every problem is the high-level path's to name
        return None
    return np.asarray(data, dtype=np.float64)


class _Reader:
    """Reads one open file; every structural problem becomes a RecordError naming file and place."""

    def __init__(self, f: h5py.File, path: Path):
        self.f, self.path, self.where = f, path, "/"

    def fail(self, problem: str, location: str | None = None):
        raise RecordError(self.path, problem, location or self.where)

    def group(self, name: str, optional: bool = False) -> h5py.Group | None:
        obj, problem = _open(self.f, name)
        if isinstance(obj, h5py.Group):
            return obj
        if problem == "absent" and optional:
            return None
        self.fail("missing group" if problem == "absent" else (problem or "not a group"), "/" + name.lstrip("/"))

    def attr(self, obj: h5py.HLObject, name: str, kind: type, *, units: str | None = None,
             optional: bool = False, default: Any = None) -> Any:
        where = f"{obj.name} attribute {name!r}"
        if name not in obj.attrs:
            if optional:
                return default
            self.fail("missing", where)
        value = obj.attrs[name]
        if kind is str:
            if isinstance(value, bytes):
                value = value.decode("utf-8")
            if not isinstance(value, str):
                self.fail(f"expected text, found {type(value).__name__}", where)
            if not _is_utf8(value):
                self.fail("text is not valid UTF-8 (the file is damaged)", where)
            return value
        if kind is int and not isinstance(value, np.integer) or (
                kind is float and not isinstance(value, (np.floating, np.integer))):
            self.fail(f"expected a number ({kind.__name__}), found {value!r}", where)
        if units is not None:
            stored = obj.attrs.get(f"{name}_units")
            if isinstance(stored, bytes):
                stored = stored.decode("utf-8")
            if stored != units:
                self.fail(f"units {stored!r}, expected {units!r}", where)
        return kind(value)

    def json(self, obj: h5py.HLObject, name: str) -> Any:
        text = self.attr(obj, name, str)
        try:
            return json.loads(text)
        except ValueError as exc:
            self.fail(f"not valid JSON ({exc})", f"{obj.name} attribute {name!r}")

    def text_attrs(self, group: h5py.Group) -> dict[str, str]:
        return {key: self.attr(group, key, str) for key in group.attrs}

    # ----------------------------------------------------------------- blocks

    def header(self) -> int:
        fmt = self.attr(self.f, "format", str, optional=True)
        if fmt != FORMAT_NAME:
            self.fail(f"not a virtual_lab record (format attribute {fmt!r}, expected {FORMAT_NAME!r})", "/")
        version = self.attr(self.f, "format_version", str)
        if version.split(".")[0] != FORMAT_VERSION.split(".")[0]:
            self.fail(f"format_version {version!r} is not supported (this reader: {FORMAT_VERSION})", "/")
        n = self.attr(self.f, "n_cycles", int, units="")
        if n < 0:
            self.fail(f"n_cycles = {n} is negative", "/")
        return n

    def start(self) -> Start:
        g = self.group("start")
        self.where = "/start"
        specimen = None
        sp = self.group("start/specimen", optional=True)
        if sp is not None:
            self.where = "/start/specimen"
            specimen = Specimen(**{name: self.attr(sp, name, float, units=units, optional=(name == "dry_mass"))
                                   for name, units in Specimen.UNITS.items()},
                                description=self.attr(sp, "description", str, optional=True, default=""))
            self.where = "/start"
        return Start(source=self.attr(g, "source", str), rig_text=self.attr(g, "rig_text", str),
                     protocol_text=self.attr(g, "protocol_text", str),
                     software_versions=self.text_attrs(self.group("start/software_versions")),
                     seed=self.attr(g, "seed", int, units="", optional=True),
                     fidelity=self.text_attrs(self.group("start/fidelity")),
                     metadata=self.json(g, "metadata_json"), specimen=specimen)

    def channels(self) -> dict[str, Channel]:
        cg = self.group("channels")
        out = {}
        for name in cg:
            self.where = where = f"/channels/{name}"
            g = self.group(where)
            quantity = self.attr(g, "quantity", str)
            if quantity not in QUANTITIES:
                self.fail(f"quantity {quantity!r} is not one of {sorted(QUANTITIES)}")
            q = QUANTITIES[quantity]
            cal, gal = self.group(f"{where}/calibration"), self.group(f"{where}/galvanometer")
            self.where = f"{where}/calibration"
            calibration = Calibration(
                sensitivity=self.attr(cal, "sensitivity", float, units=f"m/{q}"),
                zero_offset=self.attr(cal, "zero_offset", float, units="m"),
                shunt_value=self.attr(cal, "shunt_value", float, units=q, optional=True),
                shunt_step=self.attr(cal, "shunt_step", float, units="m", optional=True),
                excitation=self.attr(cal, "excitation", float, units="V", optional=True),
                note=self.attr(cal, "note", str, optional=True, default=""),
                reading_resolution=self.attr(cal, "reading_resolution", float, units="m", optional=True))
            self.where = f"{where}/galvanometer"
            galvanometer = Galvanometer(
                model=self.attr(gal, "model", str, optional=True, default=""),
                **{k: self.attr(gal, k, float, units=u, optional=True) for k, u in Galvanometer.UNITS.items()})
            self.where = where
            out[name] = Channel(name=name, quantity=quantity, calibration=calibration, galvanometer=galvanometer,
                                units=self.attr(g, "units", str), description=self.attr(g, "description", str,
                                                                                      optional=True, default=""))
        return out

    def dataset(self, group: h5py.Group | None, name: str, units: str) -> tuple[np.ndarray | None, str]:
        """``(array, "")`` or ``(None, problem)`` for a 1-D numeric dataset with the right units."""
        if group is not None:
            data = _healthy_array(group.id, name, units)
            if data is not None:
                return data, ""
        # absent, damaged or not what it should be: the high-level calls say how
        where = f"{group.name}/{name}" if group is not None else name
        try:
            obj, problem = _open(group, name) if group is not None else (None, "absent")
            if obj is None:
                return None, f"{where} is {problem}"
            if not isinstance(obj, h5py.Dataset):
                return None, f"{where} is not a dataset"
            stored = obj.attrs.get("units")
            if isinstance(stored, bytes):
                stored = stored.decode("utf-8")
            if stored != units:
                return None, f"{where} has units {stored!r}, expected {units!r}"
            if obj.ndim != 1 or obj.dtype.kind not in "fiu":
                return None, f"{where} is not a 1-D numeric array ({obj.dtype}, shape {obj.shape})"
            data = obj[()]
        except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
            return None, f"{where} is unreadable ({type(exc).__name__}: {exc})"
        return np.asarray(data, dtype=np.float64), ""

    def cycle(self, index: int, channels: Mapping[str, Channel]) -> dict[str, Any]:
        name = cycle_name(index)
        self.where = where = f"/cycles/{name}"
        g, problem = _open(self.f["cycles"], name)
        if not isinstance(g, h5py.Group):
            self.fail(f"cycle missing: the file says n_cycles = {self.f.attrs['n_cycles']}" if problem == "absent"
                      else f"cycle {problem or 'is not a group'}")
        repetition = self.attr(g, "repetition", int, units="")
        flags = list(self.attr_list(g, "flags"))
        raw = {"repetition": repetition, "label": self.attr(g, "label", str, optional=True, default=""),
               "flags": flags, "traces": {}}
        prefix = f"cycle {index} (repetition {repetition})"

        def named(ch: str, kind: str | None = None) -> bool:
            return any(p is not None and p[1] == ch and (kind is None or p[0] == kind) for p in map(parse_flag, flags))

        def flag(kind: str, ch: str, detail: str) -> None:
            flags.append(make_flag(kind, ch, f"{prefix}: {detail}"))

        time, problem = self.dataset(g, "time", "s")
        if time is None:
            flag(FLAG_BAD_DATA, "time", f"{problem}; no trace loaded")
            time = np.zeros(0)
        elif (not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0)) and not named("time"):
            flag(FLAG_BAD_DATA, "time", "sample times are non-finite or not strictly increasing")
        raw["time"] = time
        lines, problem = self.dataset(g, "timing_lines", "s")
        if lines is None:
            flag(FLAG_BAD_DATA, "timing_lines", f"{problem}; no timing line loaded")
            lines = np.zeros(0)
        elif not np.all(np.isfinite(lines)) and not named("timing_lines"):
            flag(FLAG_BAD_DATA, "timing_lines", "non-finite timing-line times")
        raw["timing_lines"] = lines
        tg, problem = _open(g, "traces")
        if problem not in ("", "absent") or (tg is not None and not isinstance(tg, h5py.Group)):
            for ch in channels:
                flag(FLAG_BAD_DATA, ch, f"{where}/traces {problem or 'is not a group'}; no trace loaded")
            return raw
        for ch in channels:
            if tg is None or ch not in tg:
                if not named(ch, FLAG_MISSING_CHANNEL):
                    flag(FLAG_MISSING_CHANNEL, ch, f"no trace {where}/traces/{ch} in the file")
                continue
            arr, problem = self.dataset(tg, ch, "m")
            if arr is None:
                flag(FLAG_BAD_DATA, ch, f"{problem}; trace not loaded")
            elif arr.shape != time.shape:
                flag(FLAG_BAD_DATA, ch, f"{arr.size} samples for {time.size} sample times; trace not loaded")
            else:
                if not np.all(np.isfinite(arr)) and not named(ch):
                    flag(FLAG_BAD_DATA, ch, f"{int(np.sum(~np.isfinite(arr)))} non-finite samples, loaded as stored")
                raw["traces"][ch] = arr
        for extra in (list(tg) if tg is not None else []):
            if extra not in channels:
                flag(FLAG_BAD_DATA, extra, f"trace {where}/traces/{extra} of an undeclared channel; not loaded")
        return raw

    def attr_list(self, obj: h5py.HLObject, name: str) -> list[str]:
        if name not in obj.attrs:
            return []
        value = obj.attrs[name]
        values = np.atleast_1d(value).tolist()
        out = [v.decode("utf-8", "surrogateescape") if isinstance(v, bytes) else v for v in values]
        if not all(isinstance(v, str) and _is_utf8(v) for v in out):
            self.fail("expected a list of valid UTF-8 text", f"{obj.name} attribute {name!r}")
        return out

    def truth(self, raws: list[dict[str, Any] | None], known: int = 0, cache: "RecordCache | None" = None) -> Truth | None:
        """The truth group; the cycles below ``known`` come from ``cache`` (their ``raws`` are None)."""
        t = self.group("truth", optional=True)
        if t is None:
            return None
        self.where = "/truth"
        metadata = self.json(t, "metadata_json")
        tc = self.group("truth/cycles")
        cycles = {}
        for name in tc:
            self.where = where = f"/truth/cycles/{name}"
            if not name.isdigit() or int(name) >= len(raws):
                self.fail(f"no cycle {name} in /cycles (n_cycles = {len(raws)})")
            if int(name) < known:  # read from an earlier snapshot (its flags are in the cached cycle)
                if int(name) in cache.truth:
                    cycles[int(name)] = cache.truth[int(name)]
                continue
            index, raw = int(name), raws[int(name)]
            prefix = f"cycle {index} (repetition {raw['repetition']})"
            values, ok = {}, True
            group = tc[name]
            for field_, units in TruthCycle.UNITS.items():
                arr, problem = self.dataset(group, field_, units)
                if arr is None or arr.shape != raw["time"].shape or not np.all(np.isfinite(arr)):
                    problem = problem or (f"{where}/{field_}: {arr.size} samples for {raw['time'].size} sample times"
                                          if arr.shape != raw["time"].shape else f"{where}/{field_}: non-finite")
                    raw["flags"].append(make_flag(FLAG_BAD_DATA, f"truth.{field_}",
                                                  f"{prefix}: {problem}; truth of this cycle not loaded"))
                    ok = False
                    break
                values[field_] = arr
            if ok:
                cycles[index] = TruthCycle(**values)
        return Truth(cycles=cycles, metadata=metadata)

    def table(self, name: str, columns: Mapping[str, tuple[Any, str]]) -> dict[str, list]:
        g = self.group(name)
        out, n = {}, None
        for col, (dtype, units) in columns.items():
            self.where = where = f"/{name}/{col}"
            ds, problem = _open(g, col)
            if not isinstance(ds, h5py.Dataset) or ds.ndim != 1:
                self.fail("missing" if problem == "absent" else (problem or "not a 1-D dataset"))
            stored = ds.attrs.get("units")
            if stored != units:
                self.fail(f"units {stored!r}, expected {units!r}")
            if n is not None and ds.shape[0] != n:
                self.fail(f"{ds.shape[0]} rows, the other columns have {n}")
            n = ds.shape[0]
            out[col] = ds.asstr("utf-8", "surrogateescape")[()].tolist() if dtype is _STR else ds[()].tolist()
            if dtype is _STR and not all(_is_utf8(v) for v in out[col]):
                self.fail("text is not valid UTF-8 (the file is damaged)")
        return out

    def readings(self) -> list[Reading]:
        t = self.table("readings", READING_COLUMNS)
        self.where = "/readings"
        def opt(x):
            return None if np.isnan(x) else x
        return [Reading(repetition=rep, label=label, burette_water=opt(w), burette_air=opt(a), dial_height=opt(h))
                for rep, label, w, a, h in zip(t["repetition"], t["label"], t["burette_water"],
                                               t["burette_air"], t["dial_height"])]

    def events(self) -> list[Event]:
        t = self.table("events", EVENT_COLUMNS)
        out = []
        for i, (kind, time, step, detail, values) in enumerate(
                zip(t["kind"], t["time"], t["step"], t["detail"], t["values_json"])):
            self.where = f"/events row {i}"
            try:
                values = json.loads(values)
            except ValueError as exc:
                self.fail(f"values_json is not valid JSON ({exc})")
            out.append(Event(kind=kind, time=None if np.isnan(time) else time,
                             step=None if step == NO_STEP else step, values=values, detail=detail))
        return out

    def stop(self) -> Stop | None:
        g = self.group("stop", optional=True)
        if g is None:
            return None
        self.where = "/stop"
        return Stop(self.attr(g, "exit_status", str), self.attr(g, "reason", str))

    def record(self, cache: "RecordCache | None" = None) -> Record:
        return self.with_journal(self.snapshot(cache), cache)

    def snapshot(self, cache: "RecordCache | None" = None) -> "_Snapshot":
        """What the file itself holds (without its journal)."""
        n = self.header()
        start = self.start()
        channels = self.channels()
        self.group("cycles")
        known = cache._usable(self, start, channels, n) if cache is not None else 0
        raws = [None] * known + [self.cycle(i, channels) for i in range(known, n)]
        extra = sorted(set(self.f["cycles"]) - {cycle_name(i) for i in range(n)})
        if extra:
            self.fail(f"groups {extra} beyond n_cycles = {n}", "/cycles")
        truth = self.truth(raws, known, cache)
        cycles = list(cache.cycles[:known]) if known else []
        for i in range(known, n):
            self.where = f"/cycles/{cycle_name(i)}"
            cycles.append(CycleRecord(**raws[i]))
        readings, events, stop = self.readings(), self.events(), self.stop()
        self.where = "/"
        jid = self.attr(self.f, JOURNAL_ATTR, str, optional=True) if stop is None else None
        return _Snapshot(start, channels, tuple(cycles), tuple(readings), tuple(events), stop, truth, jid)

    def with_journal(self, snap: "_Snapshot", cache: "RecordCache | None") -> Record:
        """The record of a snapshot and, for a run in journal mode that has not closed the file,
        its journal."""
        cycles, readings, events, truth = list(snap.cycles), list(snap.readings), list(snap.events), snap.truth
        stop = snap.stop
        if snap.jid is not None:
            truth, stop = self.journal(snap.jid, snap.channels, cycles, truth, readings, events, cache)
        self.where = "/"
        if cache is not None:
            cache._keep(snap.start, snap.channels, cycles, {} if truth is None else truth.cycles)
        return Record(start=snap.start, channels=snap.channels, cycles=cycles, readings=readings, events=events,
                      stop=stop, truth=truth)

    def journal(self, jid: str, channels: Mapping[str, Channel], cycles: list, truth: Truth | None,
                readings: list, events: list, cache: "RecordCache | None") -> tuple[Truth | None, Stop | None]:
        """Extend the snapshot's cycles, readings and events with those of its journal (if it is
        there and its id is ``jid``); returns the truth with the journal's cycles added and the
        stop block of the journal's close (None if the run has not closed)."""
        path = journal_path(self.path)
        self.where = f"journal {path.name}"
        known = cache._journal_state(path, jid) if cache is not None else None
        offset, batches = (known.offset, known.batches) if known is not None else (0, [])
        try:
            found = read_journal(path, jid, offset)
        except JournalContentError as exc:
            self.fail(f"the journal beside the file is not a virtual_lab journal: {exc}", str(path))
        except OSError as exc:
            self.fail(f"the journal beside the file cannot be read ({type(exc).__name__}: {exc})", str(path))
        if found is None and offset == 0:
            return truth, None  # none, or another file's
        if found is not None:
            batches = batches + found.batches
            offset = found.offset
        if cache is not None:
            cache._journal = _JournalState(path, jid, offset, batches)
        truth_cycles = dict(truth.cycles) if truth is not None else {}
        reused = cache.cycles if cache is not None else []

        def make(jc: JournalCycle):
            if jc.index < len(reused):  # decoded from this journal on an earlier read
                return reused[jc.index], (cache.truth.get(jc.index) if cache is not None else None)
            return _journal_cycle(jc, channels)

        try:
            taken, stop = merge(cycles, truth_cycles, readings, events, batches, make)
        except InputError as exc:
            self.fail(f"the journal beside the file holds an invalid cycle: {exc}", str(path))
        if taken and truth_cycles:
            truth = Truth(cycles=truth_cycles, metadata=truth.metadata if truth is not None else {})
        return truth, stop


def _journal_cycle(jc: JournalCycle, channels: Mapping[str, Channel]) -> tuple[CycleRecord, TruthCycle | None]:
    """A journal's cycle as :meth:`_Reader.cycle` reads the same cycle from the file: the traces
    in the channels' order, and the flag it adds for a channel without a trace (a journal only
    holds cycles the writer accepted, so no other flag of the reader's can apply)."""
    name = cycle_name(jc.index)
    flags = list(jc.flags)
    prefix = f"cycle {jc.index} (repetition {jc.repetition})"
    extra = [ch for ch in jc.traces if ch not in channels]
    if extra:
        raise InputError(f"journal cycle {jc.index} traces", extra, f"traces of the declared channels {list(channels)}")
    traces = {}
    for ch in channels:
        if ch not in jc.traces:
            if not any(p is not None and p[0] == FLAG_MISSING_CHANNEL and p[1] == ch for p in map(parse_flag, flags)):
                flags.append(make_flag(FLAG_MISSING_CHANNEL, ch, f"{prefix}: no trace /cycles/{name}/traces/{ch} in the file"))
            continue
        traces[ch] = jc.traces[ch]
    cycle = CycleRecord(repetition=jc.repetition, label=jc.label, flags=flags, time=jc.time,
                        timing_lines=jc.timing_lines, traces=traces)
    return cycle, (TruthCycle(**jc.truth) if jc.truth is not None else None)


@dataclass(frozen=True)
class _Snapshot:
    """What one HDF5 file holds, read (:meth:`_Reader.snapshot`)."""

    start: Start
    channels: dict
    cycles: tuple
    readings: tuple
    events: tuple
    stop: Stop | None
    truth: Truth | None
    jid: str | None


def _signature(path: Path) -> tuple | None:
    """What tells one published file from another: a snapshot is a new file renamed into place
    (a new inode, its own size and times), never one changed in place."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


@dataclass
class _JournalState:
    """What a :class:`RecordCache` keeps of a journal: decoded up to ``offset``."""

    path: Path
    jid: str
    offset: int
    batches: list


class RecordCache:
    """The cycles (and their truth) read so far from the snapshots of one growing record file,
    so that :func:`read_record` of the next snapshot reads only the cycles new in it.

    A :class:`RecordWriter` only appends: a published cycle, its truth and everything the reader
    derives from them (values, flags) never change in later snapshots, and the record's start
    block and channels are written when it is created.  So a cycle read from one snapshot is the
    cycle every later snapshot holds, and ``read_record(path, cache=c)`` returns the record that
    ``read_record(path)`` returns (``tests/unit/test_records_cache.py``).  The cache is used only
    while the file's start block and channels equal those it was filled from, it holds no more
    cycles than the file, and the file's last cached cycle has the repetition the cache holds for
    it; otherwise it is emptied and the file read whole.  Only for the snapshots of one writer: a
    file rewritten in place under the same start block (not something virtual_lab does) would
    defeat the checks.
    """

    def __init__(self) -> None:
        self.cycles: list[CycleRecord] = []
        self.truth: dict[int, TruthCycle] = {}
        self._key: tuple[Start, dict] | None = None
        self._journal: _JournalState | None = None
        self._snapshot: tuple[tuple, _Snapshot] | None = None  # the last file read whole, by signature

    def _journal_state(self, path: Path, jid: str) -> "_JournalState | None":
        """The journal decoded so far, if it is this one (same file, same id, not shorter)."""
        j = self._journal
        try:
            if j is not None and j.path == path and j.jid == jid and path.stat().st_size >= j.offset:
                return j
        except OSError:
            pass
        self._journal = None
        return None

    def _usable(self, reader: "_Reader", start: Start, channels: Mapping[str, Channel], n: int) -> int:
        """How many leading cycles of the open file can be taken from the cache (0: read it whole)."""
        known = min(len(self.cycles), n)
        try:
            same = self._key is not None and self._key[0] == start and self._key[1] == dict(channels)
            if same and known:
                g = reader.f["cycles"][cycle_name(known - 1)]
                same = int(g.attrs["repetition"]) == self.cycles[known - 1].repetition
        except Exception:  # noqa: BLE001 -- anything unexpected: read the file whole
            same = False
        if not same:
            self.cycles, self.truth, self._key, self._journal, self._snapshot = [], {}, None, None, None
            return 0
        return known

    def _keep(self, start: Start, channels: Mapping[str, Channel], cycles: list[CycleRecord],
              truth: Mapping[int, TruthCycle]) -> None:
        self._key = (start, dict(channels))
        self.cycles = list(cycles)
        self.truth = dict(truth)


def read_record(path: str | os.PathLike, *, cache: RecordCache | None = None) -> Record:
    """Read a record file written by :func:`write_record` or :class:`RecordWriter`.

    ``cache``: a :class:`RecordCache` kept across the snapshots of one :class:`RecordWriter`'s
    file: only the cycles new since the last read are read (the same record).

    Raises :class:`RecordError` naming the file, the place in it and the problem when the file is
    missing, truncated, corrupted in its structure or not a virtual_lab record. A cycle with a
    missing or unreadable trace (e.g. a Fletcher-32 checksum failure) is loaded with a flag naming
    the cycle and the channel (``CycleRecord.flags``), never dropped silently.
    """
    path = Path(path)
    if not path.exists():
        raise RecordError(path, "no such file")
    if path.is_dir():
        raise RecordError(path, "a directory, not a record file")
    sig = _signature(path) if cache is not None else None
    if sig is not None and cache._snapshot is not None and cache._snapshot[0] == sig:
        # the same file as the last read (a growing run between two snapshots): its journal only
        reader = _Reader(None, path)
        try:
            return reader.with_journal(cache._snapshot[1], cache)
        except RecordError:
            raise
        except InputError as exc:
            raise RecordError(path, f"invalid content: {exc}", reader.where) from None
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        # HDF5's own message may span lines (timestamps, offsets): one line for the error
        raise RecordError(path, f"not a readable HDF5 file (truncated or corrupted?): {' '.join(str(exc).split())}") from None
    reader = _Reader(f, path)
    try:
        with f:
            snap = reader.snapshot(cache)
        if cache is not None:
            cache._snapshot = (sig, snap) if sig is not None and sig == _signature(path) else None
        return reader.with_journal(snap, cache)
    except RecordError:
        raise
    except InputError as exc:
        raise RecordError(path, f"invalid content: {exc}", reader.where) from None
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
        raise RecordError(path, f"unreadable ({type(exc).__name__}: {exc})", reader.where) from None
