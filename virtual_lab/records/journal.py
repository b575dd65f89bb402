"""The journal of a growing run file: what a :class:`~.hdf5.RecordWriter` has published since the
last snapshot of the HDF5 file, one checksummed entry per publish, appended to ``<file>.journal``.

Why: a published cycle must survive a kill at any moment.  Publishing by replacing the HDF5 file
whole makes every publish cost the whole file (O(N²) bytes over a run of N recorded cycles) and
a new copy of HDF5's metadata: the AASHTO T 307 run spent 0.35 s of its 0.73 s in its 76
publishes (docs/performance.md, "Eighth pass").  In journal mode the writer appends each publish
to the journal instead (one ``write`` of a few tens of kB), and replaces the HDF5 file whole only
every ``snapshot_interval`` seconds and at the close, which removes the journal.  A killed run
leaves the last HDF5 snapshot and the journal; :func:`~.hdf5.read_record` reads the two as one
record (every completed cycle), and a run resumed or closed folds the journal into the file.
Readers other than virtual_lab see the HDF5 snapshot, at most ``snapshot_interval`` old.

Format (``virtual_lab.journal`` 1.0; docs/records.md): a sequence of entries, each::

    b"VLJ1"  uint32 json_bytes  uint64 blob_bytes  uint32 crc32(json + blob)   (little-endian)
    json (UTF-8)  blob (little-endian float64 arrays, in the order the json lists them)

The first entry is the head, ``{"format", "version", "id"}``: ``id`` is the ``journal`` attribute
of the HDF5 file it belongs to (a journal beside a file with another id, or none, is ignored).
Each later entry is one publish: ``{"cycles": [...], "first_reading", "readings": [...],
"first_event", "events": [...]}`` (the close's with ``"stop": [exit_status, reason]``), each cycle ``{"index", "repetition", "label", "flags",
"samples", "lines", "traces": [names], "truth": bool}`` with its arrays in the blob (time, timing
lines, the traces in that order, then the truth's fields in ``TruthCycle.UNITS`` order).  An
entry is appended with one ``write``; a kill inside it leaves a short or unchecked last entry,
which the reader drops: only whole entries whose checksum agrees are read, up to the first that
is not (after it nothing is trusted).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from virtual_lab.events import Event

from .model import Reading, Stop, TruthCycle, to_json

JOURNAL_FORMAT = "virtual_lab.journal"
JOURNAL_VERSION = "1.0"
MAGIC = b"VLJ1"
_HEAD = struct.Struct("<4sIQI")
_F8 = np.dtype("<f8")


def journal_path(path: str | os.PathLike) -> Path:
    """``run.h5`` -> ``run.h5.journal``."""
    p = Path(path)
    return p.with_name(p.name + ".journal")


def journal_id(start, generation: int) -> str:
    """The id tying a journal to its HDF5 file: the file's generation (0 for a new run, one more
    for each resume, which rewrites the file) and a digest of the start block's texts, seed and
    metadata (a journal of another run beside a file never passes for its own)."""
    digest = hashlib.sha256()
    for part in (start.source, start.rig_text, start.protocol_text, repr(start.seed), to_json(start.metadata)):
        digest.update(part.encode("utf-8", "surrogatepass"))
        digest.update(b"\0")
    return f"{int(generation)}:{digest.hexdigest()[:32]}"


def _float(v) -> float | None:
    """A reading's or event's number as the HDF5 table gives it back: float, None for None or NaN."""
    if v is None:
        return None
    v = float(v)
    return None if math.isnan(v) else v


def _entry(doc: dict, arrays: list[np.ndarray]) -> bytes:
    text = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8", "surrogatepass")
    blob = b"".join(np.ascontiguousarray(a, dtype=_F8).tobytes() for a in arrays)
    crc = zlib.crc32(blob, zlib.crc32(text))
    return _HEAD.pack(MAGIC, len(text), len(blob), crc) + text + blob


def batch_entry(first_cycle: int, cycles: list, truth: Mapping[int, TruthCycle], first_reading: int,
                readings: list[Reading], first_event: int, events: list[Event], stop: Stop | None = None) -> bytes:
    """One publish as a journal entry (see the module docstring); ``stop``: the close's."""
    arrays: list[np.ndarray] = []
    docs = []
    for k, c in enumerate(cycles):
        index = first_cycle + k
        tc = truth.get(index)
        docs.append({"index": index, "repetition": int(c.repetition), "label": c.label, "flags": list(c.flags),
                     "samples": int(c.time.size), "lines": int(c.timing_lines.size), "traces": list(c.traces),
                     "truth": tc is not None})
        arrays += [c.time, c.timing_lines, *c.traces.values()]
        if tc is not None:
            arrays += [getattr(tc, name) for name in TruthCycle.UNITS]
    doc = {"cycles": docs, "first_reading": int(first_reading),
           "readings": [[int(r.repetition), r.label, _float(r.burette_water), _float(r.burette_air),
                         _float(r.dial_height)] for r in readings],
           "first_event": int(first_event),
           "events": [[e.kind, _float(e.time), None if e.step is None else int(e.step), e.detail, to_json(e.values)]
                      for e in events]}
    if stop is not None:
        doc["stop"] = [stop.exit_status, stop.reason]
    return _entry(doc, arrays)


def head_entry(jid: str) -> bytes:
    return _entry({"format": JOURNAL_FORMAT, "version": JOURNAL_VERSION, "id": jid}, [])


class JournalWriter:
    """Appends entries to a journal file (created, or emptied, with its head entry)."""

    def __init__(self, path: str | os.PathLike, jid: str):
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        self._size = 0
        try:
            self.append(head_entry(jid))
        except BaseException:
            self.close()
            raise

    def append(self, entry: bytes) -> None:
        """Write one entry; if the write fails, the journal is cut back to its last whole entry."""
        try:
            view = memoryview(entry)
            offset = self._size
            while view:
                n = os.pwrite(self._fd, view, offset)
                view, offset = view[n:], offset + n
        except BaseException:
            try:
                os.ftruncate(self._fd, self._size)
            except OSError:
                pass
            raise
        self._size += len(entry)

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        fd, self._fd = self._fd, -1
        if fd >= 0:
            os.close(fd)

    def remove(self) -> None:
        self.close()
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass


@dataclass
class JournalCycle:
    """A cycle as the journal holds it (turned into a CycleRecord by the HDF5 reader's rules)."""

    index: int
    repetition: int
    label: str
    flags: list[str]
    time: np.ndarray
    timing_lines: np.ndarray
    traces: dict[str, np.ndarray]
    truth: dict[str, np.ndarray] | None


@dataclass
class JournalBatch:
    cycles: list[JournalCycle] = field(default_factory=list)
    first_reading: int = 0
    readings: list[Reading] = field(default_factory=list)
    first_event: int = 0
    events: list[Event] = field(default_factory=list)
    stop: Stop | None = None


class JournalContentError(ValueError):
    """A whole, checksummed entry whose content is not what the writer writes."""


def _batch(doc: Any, blob: memoryview) -> JournalBatch:
    if not isinstance(doc, dict):
        raise JournalContentError("an entry is not a JSON object")
    arrays = np.frombuffer(blob, dtype=_F8)
    pos = 0

    def take(n: int) -> np.ndarray:
        nonlocal pos
        if not isinstance(n, int) or n < 0 or pos + n > arrays.size:
            raise JournalContentError("the arrays of an entry do not match its description")
        out = arrays[pos:pos + n].copy()
        pos += n
        return out

    out = JournalBatch(first_reading=int(doc["first_reading"]), first_event=int(doc["first_event"]))
    for c in doc["cycles"]:
        n = c["samples"]
        time, lines = take(n), take(c["lines"])
        traces = {str(name): take(n) for name in c["traces"]}
        truth = {name: take(n) for name in TruthCycle.UNITS} if c["truth"] else None
        out.cycles.append(JournalCycle(int(c["index"]), int(c["repetition"]), str(c["label"]),
                                       [str(f) for f in c["flags"]], time, lines, traces, truth))
    if pos != arrays.size:
        raise JournalContentError("an entry holds more arrays than it describes")
    out.readings = [Reading(repetition=int(rep), label=str(label), burette_water=w, burette_air=a, dial_height=h)
                    for rep, label, w, a, h in doc["readings"]]
    out.events = [Event(kind=kind, time=time, step=step, values=json.loads(values), detail=detail)
                  for kind, time, step, detail, values in doc["events"]]
    if doc.get("stop") is not None:
        exit_status, reason = doc["stop"]
        out.stop = Stop(exit_status, reason)
    return out


@dataclass
class JournalRead:
    """What :func:`read_journal` found: the batches of the whole entries after ``offset``, the
    offset after the last of them, and whether bytes after it were dropped (a short or damaged
    last entry: the writer was killed inside it)."""

    batches: list[JournalBatch]
    offset: int
    dropped: bool


def read_journal(path: str | os.PathLike, jid: str, offset: int = 0) -> JournalRead | None:
    """The entries of the journal at ``path`` from ``offset`` (0: the head, checked against
    ``jid``); None if there is no journal, or it is not the journal of the file with id ``jid``.
    Raises :class:`JournalContentError` for a checksummed entry that cannot be the writer's."""
    try:
        with open(path, "rb") as fh:
            fh.seek(offset)
            data = memoryview(fh.read())
    except FileNotFoundError:
        return None
    pos, batches = 0, []
    while pos + _HEAD.size <= len(data):
        magic, n_text, n_blob, crc = _HEAD.unpack_from(data, pos)
        end = pos + _HEAD.size + n_text + n_blob
        if magic != MAGIC or end > len(data) or n_blob % 8:
            break
        text = data[pos + _HEAD.size:pos + _HEAD.size + n_text]
        blob = data[pos + _HEAD.size + n_text:end]
        if zlib.crc32(blob, zlib.crc32(text)) != crc:
            break
        try:
            doc = json.loads(bytes(text).decode("utf-8", "surrogatepass"))
        except ValueError as exc:
            raise JournalContentError(f"an entry's description is not JSON ({exc})") from None
        if offset == 0 and pos == 0:
            if not isinstance(doc, dict) or doc.get("format") != JOURNAL_FORMAT or doc.get("id") != jid:
                return None
        else:
            try:
                batches.append(_batch(doc, blob))
            except JournalContentError:
                raise
            except (KeyError, TypeError, ValueError) as exc:
                raise JournalContentError(f"an entry is not a journal batch ({type(exc).__name__}: {exc})") from None
        pos = end
    if offset == 0 and pos == 0:
        return None  # not even a whole head: the writer was killed while creating it
    return JournalRead(batches, offset + pos, pos < len(data))


def merge(cycles: list, truth: dict, readings: list, events: list, batches: Iterable[JournalBatch],
          make_cycle) -> tuple[int, Stop | None]:
    """Extend the lists of a record read from the HDF5 snapshot with the journal's batches, in
    order: a batch's cycles (readings, events) that continue them exactly are appended, the ones
    the snapshot already holds are skipped, and a gap stops the merge (nothing after it is
    trusted).  ``make_cycle(JournalCycle) -> (CycleRecord, TruthCycle | None)`` applies the
    reader's rules.  Returns the number of cycles taken from the journal and the stop block of
    the close's entry, if it was merged (the run closed; its last snapshot not yet written)."""
    taken, stop = 0, None
    for b in batches:
        for jc in b.cycles:
            if jc.index < len(cycles):
                continue
            if jc.index > len(cycles):
                return taken, None
            cycle, tc = make_cycle(jc)
            cycles.append(cycle)
            if tc is not None:
                truth[jc.index] = tc
            taken += 1
        for first, items, have in ((b.first_reading, b.readings, readings), (b.first_event, b.events, events)):
            if first > len(have):
                return taken, None
            have.extend(items[len(have) - first:])
        if b.stop is not None:
            return taken, b.stop
    return taken, stop
