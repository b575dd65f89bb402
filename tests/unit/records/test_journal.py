"""RecordWriter's journal mode (records/journal.py): a killed run's snapshot and journal read as
the record the whole-file writer would have left, whatever byte the journal was cut at.

The reference is the same sequence of appends written without a journal (every publish a whole
file, the writer's original guarantee): after every publish, ``read_record`` of the journal
mode's file must equal it exactly (every array bit for bit, every flag, reading and event).
"""

from __future__ import annotations

import os
import shutil

import h5py
import numpy as np
import pytest
from records_builders import make_cycle, make_record

from virtual_lab.errors import InputError
from virtual_lab.events import Event
from virtual_lab.records import FLAG_BAD_DATA, FLAG_MISSING_CHANNEL, CycleRecord, Reading, RecordWriter, make_flag, read_record, write_record
from virtual_lab.records.errors import RecordError
from virtual_lab.records.hdf5 import RecordCache, journal_generation
from virtual_lab.records.journal import journal_path


def _steps(n=9, seed=3):
    """What a run publishes: each step a cycle (truth on all but one), an event, a reading."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        cycle, truth = make_cycle(i, rng)
        if i == 4:  # a channel absent, flagged with another kind than missing_channel: the reader adds one
            traces = dict(cycle.traces)
            del traces["load"]
            cycle = CycleRecord(repetition=cycle.repetition, time=cycle.time, traces=traces,
                                timing_lines=cycle.timing_lines, label=cycle.label,
                                flags=[make_flag(FLAG_BAD_DATA, "load", "lamp flickered")])
        event = Event("sliding_onset" if i % 2 else "contacts_open", time=None if i == 5 else 0.1 * i,
                      step=None if i == 6 else i, values={"i": i, "sigma1 [Pa]": 1.5e5 + i, "list": [1, 2.5]},
                      detail=f"step {i} — ü")
        reading = Reading(cycle.repetition, burette_water=1e-6 * (i + 1), burette_air=None if i % 3 else 2e-7,
                          dial_height=0.2032 - 1e-5 * i, label=f"after {i}")
        out.append((cycle, None if i == 1 else truth, event, reading))
    return out


def _write(writer, step):
    cycle, truth, event, reading = step
    writer.append(cycle, truth, publish=False)
    writer.add_event(event)
    writer.add_reading(reading)  # publishes the three as one


@pytest.fixture
def pair(tmp_path):
    rec = make_record(n_cycles=0)
    journal = RecordWriter(tmp_path / "j.h5", rec.start, rec.channels, journal=True, snapshot_interval=1e9)
    plain = RecordWriter(tmp_path / "p.h5", rec.start, rec.channels)
    return journal, plain, tmp_path


def test_every_publish_reads_back_as_the_whole_file_writer_left_it(pair):
    journal, plain, tmp = pair
    sizes = []
    for step in _steps():
        _write(journal, step)
        _write(plain, step)
        assert read_record(tmp / "j.h5") == read_record(tmp / "p.h5")
        sizes.append(os.path.getsize(journal_path(tmp / "j.h5")))
    # the snapshot on disk is still the first one: everything came from the journal
    with h5py.File(tmp / "j.h5", "r") as f:
        assert int(f.attrs["n_cycles"]) == 0
    assert sizes == sorted(sizes) and len(set(sizes)) == len(sizes)
    journal.close("success", "done")
    plain.close("success", "done")
    assert not journal_path(tmp / "j.h5").exists()
    assert read_record(tmp / "j.h5") == read_record(tmp / "p.h5")


def test_the_reader_flags_a_journal_cycle_as_it_flags_the_file(pair):
    """Cycle 4 lacks its load trace under a bad_data flag: the reader adds a missing_channel flag,
    the same text whether the cycle comes from the file or from the journal."""
    journal, plain, tmp = pair
    for step in _steps(5):
        _write(journal, step)
        _write(plain, step)
    a, b = read_record(tmp / "j.h5"), read_record(tmp / "p.h5")
    assert a.cycles[4].flags == b.cycles[4].flags
    assert any(f.startswith(FLAG_MISSING_CHANNEL + ":load") for f in a.cycles[4].flags)
    assert list(a.cycles[4].traces) == list(b.cycles[4].traces) == ["deflection"]


def test_a_cut_journal_reads_as_its_whole_entries(pair):
    """Cut at every entry boundary and at bytes inside each entry (a kill inside a write): the
    record is the one of the publishes whose entries are whole, never an error."""
    journal, plain, tmp = pair
    steps = _steps(6)
    boundaries, expected = [os.path.getsize(journal_path(tmp / "j.h5"))], [read_record(tmp / "j.h5")]
    for step in steps:
        _write(journal, step)
        _write(plain, step)
        boundaries.append(os.path.getsize(journal_path(tmp / "j.h5")))
        expected.append(read_record(tmp / "p.h5"))
    full = journal_path(tmp / "j.h5").read_bytes()
    copy = tmp / "cut.h5"
    shutil.copyfile(tmp / "j.h5", copy)
    rng = np.random.default_rng(0)
    for k in range(len(boundaries) - 1):
        a, b = boundaries[k], boundaries[k + 1]
        for cut in sorted({a, a + 1, a + 19, a + 20, b - 1, *rng.integers(a, b, 5).tolist()}):
            journal_path(copy).write_bytes(full[:cut])
            got = read_record(copy)
            assert got == expected[k], (k, cut)
    journal_path(copy).write_bytes(full)
    assert read_record(copy) == expected[-1]
    # not even a whole head entry (killed while the journal was created): the snapshot alone
    journal_path(copy).write_bytes(full[:10])
    assert read_record(copy) == expected[0]


def test_a_damaged_entry_ends_what_is_read(pair):
    journal, plain, tmp = pair
    boundaries = []
    expected = []
    for step in _steps(5):
        boundaries.append(os.path.getsize(journal_path(tmp / "j.h5")))
        expected.append(read_record(tmp / "j.h5"))
        _write(journal, step)
    data = bytearray(journal_path(tmp / "j.h5").read_bytes())
    where = (boundaries[2] + boundaries[3]) // 2  # inside the third publish's entry
    data[where] ^= 0x40
    journal_path(tmp / "j.h5").write_bytes(bytes(data))
    got = read_record(tmp / "j.h5")
    assert got == expected[2]  # the first two publishes; nothing after the damage is trusted


def test_a_journal_of_another_file_is_not_read(pair):
    journal, plain, tmp = pair
    for step in _steps(3):
        _write(journal, step)
    # beside a file of another run (another start block)
    other = make_record(n_cycles=0, seed=8)
    RecordWriter(tmp / "o.h5", other.start, other.channels, journal=True).close("aborted", "")
    with h5py.File(tmp / "o.h5", "r+") as f:
        del f["stop"]
    shutil.copyfile(journal_path(tmp / "j.h5"), journal_path(tmp / "o.h5"))
    assert read_record(tmp / "o.h5").cycles == []
    # beside a file written without a journal
    rec = make_record(n_cycles=2)
    write_record(rec.__class__(rec.start, rec.channels, cycles=rec.cycles[:2]), tmp / "w.h5")
    shutil.copyfile(journal_path(tmp / "j.h5"), journal_path(tmp / "w.h5"))
    assert len(read_record(tmp / "w.h5").cycles) == 2
    # beside a finished file (killed after the last snapshot, before the journal was removed)
    journal.close("success", "")
    shutil.copyfile(journal_path(tmp / "o.h5"), journal_path(tmp / "j.h5"))
    assert len(read_record(tmp / "j.h5").cycles) == 3


def test_a_journal_that_passes_its_checksum_but_not_its_content_is_an_error(pair):
    journal, plain, tmp = pair
    _write(journal, _steps(1)[0])
    path = journal_path(tmp / "j.h5")
    data = path.read_bytes()
    from virtual_lab.records.journal import _entry, head_entry, journal_id

    jid = journal_id(journal.start, 0)
    path.write_bytes(head_entry(jid) + _entry({"cycles": [{"index": 0}], "first_reading": 0, "readings": [],
                                               "first_event": 0, "events": []}, []))
    with pytest.raises(RecordError, match="journal"):
        read_record(tmp / "j.h5")
    path.write_bytes(data)
    assert len(read_record(tmp / "j.h5").cycles) == 1


def test_the_cache_reads_what_a_fresh_read_reads(pair):
    journal, plain, tmp = pair
    cache = RecordCache()
    for i, step in enumerate(_steps()):
        journal.snapshot_interval = 0.0 if i % 3 == 2 else 1e9
        _write(journal, step)
        assert read_record(tmp / "j.h5", cache=cache) == read_record(tmp / "j.h5")
    journal.close("success", "")
    assert read_record(tmp / "j.h5", cache=cache) == read_record(tmp / "j.h5")


def test_snapshots_hold_what_the_journal_held(pair):
    """With snapshot_interval 0 the file alone (what another HDF5 reader sees) holds every publish."""
    journal, plain, tmp = pair
    journal.snapshot_interval = 0.0
    for k, step in enumerate(_steps(4)):
        _write(journal, step)
        _write(plain, step)
        shutil.copyfile(tmp / "j.h5", tmp / "alone.h5")  # the file without its journal
        assert read_record(tmp / "alone.h5") == read_record(tmp / "p.h5")


def test_a_resumed_file_is_the_next_generation(tmp_path):
    rec = make_record(n_cycles=4)
    w = RecordWriter(tmp_path / "r.h5", rec.start, rec.channels, journal=True, snapshot_interval=1e9)
    for i, c in enumerate(rec.cycles[:3]):
        w.append(c, rec.truth.cycles.get(i))
    assert journal_generation(tmp_path / "r.h5") == 0
    killed = read_record(tmp_path / "r.h5")
    assert len(killed.cycles) == 3
    old_journal = journal_path(tmp_path / "r.h5").read_bytes()
    w2 = RecordWriter(tmp_path / "r.h5", rec.start, rec.channels, journal=True, overwrite=True, generation=1,
                      initial=killed)
    assert journal_generation(tmp_path / "r.h5") == 1
    with h5py.File(tmp_path / "r.h5", "r") as f:
        assert int(f.attrs["n_cycles"]) == 3  # the first snapshot holds what the old journal held
    # the old journal (generation 0) beside the new file is not read as its own
    shutil.copyfile(tmp_path / "r.h5", tmp_path / "r2.h5")
    journal_path(tmp_path / "r2.h5").write_bytes(old_journal)
    assert read_record(tmp_path / "r2.h5") == killed
    w2.append(rec.cycles[3], rec.truth.cycles.get(3))
    w2.close("success", "")
    assert read_record(tmp_path / "r.h5").cycles == rec.cycles
    assert journal_generation(write_record(rec, tmp_path / "plain.h5")) == -1


@pytest.mark.parametrize("field, value", [("snapshot_interval", -1.0), ("snapshot_interval", float("nan")),
                                          ("snapshot_interval", True), ("generation", -1), ("generation", 1.5),
                                          ("initial", "a record")])
def test_bad_journal_options_name_the_field(tmp_path, field, value):
    rec = make_record(n_cycles=0)
    with pytest.raises(InputError, match=field):
        RecordWriter(tmp_path / "x.h5", rec.start, rec.channels, journal=True, **{field: value})
    assert not (tmp_path / "x.h5").exists()


def test_initial_must_be_a_record_of_this_start(tmp_path):
    rec, other = make_record(n_cycles=1), make_record(n_cycles=1, seed=9)
    with pytest.raises(InputError, match="initial"):
        RecordWriter(tmp_path / "x.h5", rec.start, rec.channels, initial=other)


def test_a_close_whose_last_snapshot_failed_reads_as_closed(pair, monkeypatch):
    """The close is published in the journal, stop block included, before the last snapshot is
    written: a kill (here, a failed write) in between leaves the closed record."""
    journal, plain, tmp = pair
    for step in _steps(3):
        _write(journal, step)
        _write(plain, step)
    seen = []
    journal.on_publish = lambda path, n: seen.append(read_record(path))
    journal.add_event(Event("max_time", time=9.0))
    plain.add_event(Event("max_time", time=9.0))

    def fail(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(journal, "_publish_image", fail)
    with pytest.raises(OSError):
        journal.close("success", "all done")
    plain.close("success", "all done")
    assert seen and seen[0] == read_record(tmp / "p.h5")  # what a watcher saw before the snapshot
    assert read_record(tmp / "j.h5") == read_record(tmp / "p.h5")
    assert journal_path(tmp / "j.h5").exists()
