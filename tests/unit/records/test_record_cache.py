"""Reading a growing record file snapshot by snapshot with a ``RecordCache`` (the run command's
report worker, issue 11): every read gives the record a fresh read of the same file gives, the
cache is dropped for another file, and the writer tells a watcher of every snapshot."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from records_builders import make_record

from virtual_lab.errors import InputError
from virtual_lab.records import RecordWriter, Stop, read_record, write_record
from virtual_lab.records.hdf5 import RecordCache


def _grow(record, path, on_publish):
    """Write ``record`` cycle by cycle (each cycle published with a reading, like a run)."""
    w = RecordWriter(path, record.start, record.channels, truth_metadata=record.truth.metadata, fsync=False,
                     on_publish=on_publish)
    for i, cycle in enumerate(record.cycles):
        w.append(cycle, record.truth.cycles.get(i), publish=i % 2 == 0)
        w.add_event(record.events[i % len(record.events)])
        if i % 2:
            w.add_reading(record.readings[min(i // 2, len(record.readings) - 1)])
    w.close("success")
    return w


def test_every_snapshot_read_with_the_cache_is_the_fresh_read(record, tmp_path):
    cache, seen = RecordCache(), []

    def watch(path, n):
        with_cache, fresh = read_record(path, cache=cache), read_record(path)
        assert with_cache == fresh  # every field: cycles (arrays bit for bit), truth, readings, events, stop
        assert len(fresh.cycles) == n
        seen.append(n)

    _grow(record, tmp_path / "run.h5", watch)
    # the record created (0), the publishes of cycles 0, (1 with its reading), 2, (3), 4, the close
    assert seen == [0, 1, 2, 3, 4, 5, 5]
    final = read_record(tmp_path / "run.h5", cache=cache)
    assert final == read_record(tmp_path / "run.h5") and final.stop == Stop("success")
    assert len(cache.cycles) == len(record.cycles) and set(cache.truth) == set(record.truth.cycles)


def test_cached_cycles_are_not_read_again(record, tmp_path, monkeypatch):
    """The point: a read with the cache opens only the datasets of the new cycles (and the tables)."""
    path = tmp_path / "run.h5"
    w = RecordWriter(path, record.start, record.channels, truth_metadata=record.truth.metadata, fsync=False)
    cache = RecordCache()
    for i in range(3):
        w.append(record.cycles[i], record.truth.cycles.get(i))
    read_record(path, cache=cache)
    w.append(record.cycles[3], record.truth.cycles.get(3))
    from virtual_lab.records import hdf5

    opened = []
    original = hdf5._healthy_array

    def spy(gid, name, units):
        opened.append(h5py.h5i.get_name(gid).decode())
        return original(gid, name, units)

    monkeypatch.setattr(hdf5, "_healthy_array", spy)
    back = read_record(path, cache=cache)
    assert back.cycles == record.cycles[:4]
    assert opened and all(name.endswith("000003") or "000003/" in name for name in opened), opened
    w.close()


def test_a_cache_from_another_file_is_dropped(tmp_path):
    a, b = make_record(5, seed=1), make_record(3, seed=2)
    pa, pb = write_record(a, tmp_path / "a.h5"), write_record(b, tmp_path / "b.h5")
    cache = RecordCache()
    assert read_record(pa, cache=cache) == a
    # another start block (seed 2): read whole, never the cycles of a.h5
    assert read_record(pb, cache=cache) == b and len(cache.cycles) == 3
    # the same start block but other cycles (the last cached cycle's repetition differs)
    c = make_record(5, seed=1)
    shifted = [type(cy)(repetition=cy.repetition + 100, label=cy.label, time=cy.time, traces=cy.traces,
                        timing_lines=cy.timing_lines, flags=cy.flags) for cy in c.cycles]
    c2 = type(c)(start=c.start, channels=c.channels, cycles=shifted, readings=c.readings, events=c.events,
                 stop=c.stop, truth=c.truth)
    cache = RecordCache()
    read_record(pa, cache=cache)
    pc = write_record(c2, tmp_path / "c.h5")
    assert read_record(pc, cache=cache) == read_record(pc)
    # a file with fewer cycles than the cache: its own cycles only
    d = type(a)(start=a.start, channels=a.channels, cycles=a.cycles[:2], readings=a.readings, events=a.events,
                stop=a.stop, truth=type(a.truth)(cycles={k: v for k, v in a.truth.cycles.items() if k < 2},
                                                  metadata=a.truth.metadata))
    cache = RecordCache()
    read_record(pa, cache=cache)
    pd_ = write_record(d, tmp_path / "d.h5")
    assert read_record(pd_, cache=cache) == d


def test_flags_of_a_cached_cycle_damaged_truth_are_kept(record, tmp_path):
    """A truth cycle the reader cannot load flags its cycle; read from the cache, the flag stays
    and the truth stays absent, as in a fresh read."""
    path = tmp_path / "run.h5"
    write_record(record, path)
    with h5py.File(path, "r+") as f:
        del f["truth/cycles/000002/eps1"]
        f["truth/cycles/000002"].create_dataset("eps1", data=np.zeros(3)).attrs["units"] = "m/m"
    cache = RecordCache()
    first = read_record(path, cache=cache)
    again = read_record(path, cache=cache)
    assert again == first == read_record(path)
    assert 2 not in again.truth.cycles and any("truth.eps1" in f for f in again.cycles[2].flags)


def test_on_publish_must_be_callable(record, tmp_path):
    with pytest.raises(InputError, match="on_publish"):
        RecordWriter(tmp_path / "x.h5", record.start, record.channels, on_publish="print")
    assert not (tmp_path / "x.h5").exists()
