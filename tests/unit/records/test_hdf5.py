"""HDF5 records: round trip, layout, atomic writes, the incremental writer, damaged files."""

from __future__ import annotations

import dataclasses
import json
import os

import h5py
import numpy as np
import pytest
from records_builders import channels, make_record

from virtual_lab.errors import InputError, VirtualLabError
from virtual_lab.events import Event
from virtual_lab.records import (
    FORMAT_NAME, CycleRecord, Record, RecordError, RecordWriter, Start, Stop, arrays_identical, parse_flag,
    read_record, write_record,
)
from virtual_lab.records import hdf5 as hdf5_module


def _leftovers(directory) -> list[str]:
    return sorted(name for name in os.listdir(directory) if ".tmp-" in name)


# --------------------------------------------------------------------------- round trip

def test_write_read_equal_in_every_field(record, tmp_path):
    path = write_record(record, tmp_path / "run.h5")
    back = read_record(path)
    assert back == record
    for field in ("start", "channels", "readings", "events", "stop", "truth"):
        assert getattr(back, field) == getattr(record, field), field
    assert list(back.channels) == list(record.channels)  # order kept
    for a, b in zip(record.cycles, back.cycles):
        assert a.flags == b.flags and a.repetition == b.repetition and a.label == b.label
        for name in a.traces:
            assert b.traces[name].dtype == np.float64
            assert a.traces[name].tobytes() == b.traces[name].tobytes()  # bit-identical, NaNs included
        assert a.time.tobytes() == b.time.tobytes()
        assert a.timing_lines.tobytes() == b.timing_lines.tobytes()
    for i, truth in record.truth.cycles.items():
        for name in truth.UNITS:
            assert arrays_identical(getattr(truth, name), getattr(back.truth.cycles[i], name))
    assert back.start.seed == 7 and type(back.start.seed) is int
    assert type(back.channels["load"].calibration.sensitivity) is float
    assert back.events[2].step == -5 and back.events[1].time is None and back.events[1].step is None
    assert back.readings[1].burette_air is None


def test_minimal_unfinished_record_round_trip(tmp_path):
    rec = Record(Start(source="digitised"), channels())
    back = read_record(write_record(rec, tmp_path / "r.h5"))
    assert back == rec and back.stop is None and back.truth is None and not back.is_complete


def test_compression_gives_the_same_record(record, tmp_path):
    back = read_record(write_record(record, tmp_path / "z.h5", compression="gzip", fsync=False))
    assert back == record
    with pytest.raises(InputError, match="compression"):
        write_record(record, tmp_path / "y.h5", compression="zip")


def test_every_dataset_and_numeric_attribute_has_units(record, tmp_path):
    path = write_record(record, tmp_path / "run.h5")
    checked = {"datasets": 0, "numeric attributes": 0}

    def check_attrs(name, obj):
        for key, value in obj.attrs.items():
            if isinstance(value, (np.number, int, float)) and not isinstance(value, bool):
                assert f"{key}_units" in obj.attrs, f"{name} attribute {key} has no {key}_units"
                checked["numeric attributes"] += 1

    def visit(name, obj):
        check_attrs(name, obj)
        if isinstance(obj, h5py.Dataset):
            assert "units" in obj.attrs, f"{name} has no units attribute"
            checked["datasets"] += 1

    with h5py.File(path, "r") as f:
        check_attrs("/", f)
        f.visititems(visit)
        assert f.attrs["format"] == FORMAT_NAME and f.attrs["format_version"] == "1.0"
        assert f["channels/load/calibration"].attrs["sensitivity_units"] == "m/N"
        assert f["channels/deflection/calibration"].attrs["sensitivity_units"] == "m/m"
        assert f["readings/burette_water"].attrs["units"] == "m^3"
    assert checked["datasets"] > 40 and checked["numeric attributes"] > 15


def _layout(path):
    """Every object's creation properties, attribute types and values (what a file's reader sees)."""
    out = {}

    def visit(name, obj):
        d = {}
        if isinstance(obj, h5py.Dataset):
            pl = obj.id.get_create_plist()
            d.update(dtype=obj.dtype.str, shape=obj.shape, maxshape=obj.maxshape, chunks=obj.chunks,
                     compression=obj.compression, opts=obj.compression_opts, fletcher32=obj.fletcher32,
                     fill=repr(obj.fillvalue), fill_time=pl.get_fill_time(), alloc=pl.get_alloc_time(),
                     times=pl.get_obj_track_times(), order=pl.get_attr_creation_order(),
                     values=repr(obj[()].tolist()))
        for key in obj.attrs:
            t, space = obj.attrs.get_id(key).get_type(), obj.attrs.get_id(key).get_space()
            text = t.get_class() == h5py.h5t.STRING
            d["@" + key] = (t.get_class(), space.get_simple_extent_type(), space.shape, repr(obj.attrs[key]),
                            (t.get_cset(), t.is_variable_str()) if text else t.get_size())
        out[name] = d

    with h5py.File(path, "r") as f:
        f.visititems(visit)
    return out


@pytest.mark.parametrize("compression", [None, "gzip"])
def test_low_level_writes_make_what_h5py_makes(record, tmp_path, monkeypatch, compression):
    """The cycle arrays after the first of their kind, the cycles' attributes and the table rows
    go through h5py's low-level calls; the file must hold the same objects, properties and
    attribute types as the plain h5py calls make (the reference: the writer with those shortcuts
    undone). The record has a cycle with flags and one without."""
    monkeypatch.setattr(hdf5_module, "_DCPL", {})
    assert any(c.flags for c in record.cycles) and not all(c.flags for c in record.cycles)
    fast = _layout(write_record(record, tmp_path / "fast.h5", compression=compression, fsync=False))
    assert 0 < len(hdf5_module._DCPL) < sum(1 for v in fast.values() if v.get("chunks")) / 2  # mostly shortcuts

    def plain_array(group, name, data, units, compression):
        data = np.ascontiguousarray(data)
        kwargs = {"chunks": (min(data.size, hdf5_module.CHUNK),), "fletcher32": True, "fillvalue": np.nan,
                  **({"compression": compression} if compression else {})} if data.size else {}
        group.create_dataset(name, data=data, **kwargs).attrs["units"] = units

    def plain_table(group, columns, rows, open_columns=None):
        n_new = len(next(iter(rows.values())))
        for name, (dtype, _) in columns.items():
            ds = group[name]
            n = ds.shape[0]
            ds.resize((n + n_new,))
            ds[n:] = np.array(rows[name], dtype=object if dtype is hdf5_module._STR else dtype)

    def plain_cycle(group, index, cycle, compression):
        g = group.create_group(hdf5_module.cycle_name(index))
        g.attrs["repetition"] = np.int64(cycle.repetition)
        g.attrs["repetition_units"] = ""
        g.attrs["label"] = cycle.label
        g.attrs["flags"] = np.array(cycle.flags, dtype=hdf5_module._STR)
        plain_array(g, "time", cycle.time, "s", compression)
        plain_array(g, "timing_lines", cycle.timing_lines, "s", compression)
        tg = g.create_group("traces", track_order=True)
        for name, values in cycle.traces.items():
            plain_array(tg, name, values, "m", compression)

    monkeypatch.setattr(hdf5_module, "_array", plain_array)
    monkeypatch.setattr(hdf5_module, "_append_table", plain_table)
    monkeypatch.setattr(hdf5_module, "_write_cycle", plain_cycle)
    plain = _layout(write_record(record, tmp_path / "plain.h5", compression=compression, fsync=False))
    assert fast == plain and len(fast) > 40


def test_readable_with_plain_h5py(record, tmp_path):
    path = write_record(record, tmp_path / "run.h5")
    with h5py.File(path, "r") as f:
        load = f["cycles/000000/traces/load"][()]
        assert arrays_identical(load, record.cycles[0].traces["load"])
        assert f["cycles/000000"].attrs["repetition"] == 325
        assert f["cycles/000000/time"].attrs["units"] == "s"
        assert list(f["cycles/000002"].attrs["flags"]) == record.cycles[2].flags
        assert "deflection" not in f["cycles/000002/traces"]
        cal = f["channels/load/calibration"].attrs
        assert cal["sensitivity"] == record.channels["load"].calibration.sensitivity
        assert f["readings/repetition"][()].tolist() == [1, 5, 10]
        assert np.isnan(f["readings/burette_air"][1])
        assert f["events/kind"].asstr()[()].tolist() == ["sliding_onset", "trace_off_paper", "collapse"]
        assert json.loads(f["events/values_json"].asstr()[0]) == {"sigma1": 2.5e5, "sigma3": 2e5}
        assert f["stop"].attrs["exit_status"] == "success"
        assert json.loads(f["start"].attrs["metadata_json"])["operator"] == "virtual"
        assert f["start/specimen"].attrs["height_units"] == "m"
        assert arrays_identical(f["truth/cycles/000000/force"][()], record.truth.cycles[0].force)
        assert "000001" not in f["truth/cycles"]


# --------------------------------------------------------------------------- atomic writes

def test_atomic_write_leaves_no_temporary_file(record, tmp_path):
    write_record(record, tmp_path / "run.h5")
    write_record(record, tmp_path / "run.h5")  # replacing an existing file
    assert os.listdir(tmp_path) == ["run.h5"]


def test_failure_during_write_keeps_the_old_file(record, tmp_path, monkeypatch):
    path = write_record(record, tmp_path / "run.h5")
    before = path.read_bytes()
    original = hdf5_module._write_cycle

    def failing(group, index, cycle, compression):
        if index == 3:
            raise OSError("disk full (simulated)")
        original(group, index, cycle, compression)

    monkeypatch.setattr(hdf5_module, "_write_cycle", failing)
    other = make_record(n_cycles=6, seed=99)
    with pytest.raises(OSError, match="simulated"):
        write_record(other, path)
    assert path.read_bytes() == before
    assert read_record(path) == record
    assert _leftovers(tmp_path) == []
    with pytest.raises(OSError, match="simulated"):
        write_record(other, tmp_path / "new.h5")
    assert os.listdir(tmp_path) == ["run.h5"]  # never a half file


def test_write_validates_before_touching_the_file(record, tmp_path):
    path = write_record(record, tmp_path / "run.h5")
    record.cycles.append("not a cycle")
    with pytest.raises(InputError, match=r"cycles\[5\]"):
        write_record(record, path)
    assert os.listdir(tmp_path) == ["run.h5"]


# --------------------------------------------------------------------------- incremental writer

def _parts(record):
    return record.start, record.channels


def test_writer_file_is_a_record_after_each_append(record, tmp_path):
    path = tmp_path / "long.h5"
    with RecordWriter(path, *_parts(record), truth_metadata=record.truth.metadata) as w:
        assert read_record(path).cycles == [] and read_record(path).stop is None
        w.add_reading(record.readings[0])
        assert read_record(path).readings == record.readings[:1]
        for i, cycle in enumerate(record.cycles):
            w.add_event(record.events[i % 3])
            assert w.append(cycle, record.truth.cycles.get(i)) == i
            back = read_record(path)
            assert back.cycles == record.cycles[: i + 1]
            assert back.stop is None and not back.is_complete
            assert back.truth.cycles == {k: v for k, v in record.truth.cycles.items() if k <= i}
            assert len(back.events) == i + 1
        w.add_reading(record.readings[1], publish=False)
        w.add_reading(record.readings[2], publish=False)
    back = read_record(path)
    assert back.stop == Stop("success") and back.readings == record.readings
    assert back.cycles == record.cycles and back.truth == record.truth
    assert _leftovers(tmp_path) == []
    with pytest.raises(RecordError, match="closed"):
        w.append(record.cycles[0])


def test_writer_publishes_every_k_cycles(record, tmp_path):
    path = tmp_path / "k.h5"
    w = RecordWriter(path, *_parts(record), publish_every=2, fsync=False)
    counts = []
    for cycle in record.cycles:
        w.append(cycle)
        counts.append(len(read_record(path).cycles))
    assert counts == [0, 2, 2, 4, 4] and w.n_cycles == 5 and w.n_published == 4
    w.close("aborted", "operator stopped the test")
    back = read_record(path)
    assert len(back.cycles) == 5 and back.stop == Stop("aborted", "operator stopped the test")


def test_writer_records_a_failed_run(record, tmp_path):
    path = tmp_path / "fail.h5"
    with pytest.raises(ZeroDivisionError):
        with RecordWriter(path, *_parts(record)) as w:
            w.append(record.cycles[0])
            w.add_event(Event("collapse", step=4))
            1 / 0
    back = read_record(path)
    assert back.stop.exit_status == "failed" and "ZeroDivisionError" in back.stop.reason
    assert len(back.cycles) == 1 and back.events == [Event("collapse", step=4)]


def test_writer_held_cycle_is_published_with_its_reading(record, tmp_path):
    path = tmp_path / "held.h5"
    w = RecordWriter(path, *_parts(record), truth_metadata=record.truth.metadata, fsync=False)
    w.append(record.cycles[0], record.truth.cycles.get(0))
    before = path.read_bytes()
    assert w.append(record.cycles[1], publish=False) == 1
    assert path.read_bytes() == before and w.n_published == 1  # held: the file did not change
    w.add_reading(record.readings[0])  # one snapshot: the held cycle and the reading
    back = read_record(path)
    assert back.cycles == record.cycles[:2] and back.readings == record.readings[:1] and w.n_published == 2
    w.close()
    assert read_record(path).cycles == record.cycles[:2]


def test_writer_failed_publish_keeps_the_snapshot_and_goes_on(record, tmp_path, monkeypatch):
    """A publish that fails half-way (here in the truth of its second cycle) changes nothing on
    disk, and the next publish starts again from the published snapshot: no cycle twice, none lost."""
    path = tmp_path / "retry.h5"
    w = RecordWriter(path, *_parts(record), truth_metadata=record.truth.metadata, fsync=False)
    w.append(record.cycles[0], record.truth.cycles.get(0))
    before = path.read_bytes()
    original = hdf5_module._write_truth_cycle

    def failing(f, index, truth, compression):
        raise OSError("disk full (simulated)")

    w.append(record.cycles[1], publish=False)
    monkeypatch.setattr(hdf5_module, "_write_truth_cycle", failing)
    with pytest.raises(OSError, match="simulated"):
        w.append(record.cycles[2], record.truth.cycles[0])
    assert path.read_bytes() == before and w.n_published == 1 and _leftovers(tmp_path) == []
    with RecordReadable(path) as back:  # the published file is not held open or locked by the writer
        assert back.cycles == record.cycles[:1]
    monkeypatch.setattr(hdf5_module, "_write_truth_cycle", original)
    w.close()
    back = read_record(path)
    assert back.cycles == record.cycles[:3] and back.stop == Stop("success")
    assert back.truth.cycles == {0: record.truth.cycles[0], 2: record.truth.cycles[0]}
    assert _leftovers(tmp_path) == []


class RecordReadable:
    """``read_record`` and a plain h5py open (which fails on a file another handle has locked)."""

    def __init__(self, path):
        self.path = path

    def __enter__(self):
        with h5py.File(self.path, "r"):
            pass
        return read_record(self.path)

    def __exit__(self, *exc):
        return False


def test_writer_checks_its_input(record, tmp_path):
    path = write_record(record, tmp_path / "exists.h5")
    with pytest.raises(InputError, match="path"):
        RecordWriter(path, *_parts(record))
    w = RecordWriter(path, *_parts(record), overwrite=True)
    assert read_record(path).cycles == []
    with pytest.raises(InputError, match=r"cycles\[0\].traces.deflection"):
        w.append(CycleRecord(1, np.arange(3.0), {"load": np.zeros(3)}))
    with pytest.raises(InputError, match="publish_every"):
        RecordWriter(tmp_path / "x.h5", *_parts(record), publish_every=0)
    with pytest.raises(InputError, match="truth"):
        RecordWriter(tmp_path / "y.h5", Start(source="digitised"), channels(), truth_metadata={})
    with pytest.raises(InputError):
        w.add_reading("5 cc")
    assert _leftovers(tmp_path) == []


def test_writer_and_write_record_give_the_same_record(record, tmp_path):
    with RecordWriter(tmp_path / "inc.h5", *_parts(record), truth_metadata=record.truth.metadata,
                      fsync=False) as w:
        for i, cycle in enumerate(record.cycles):
            w.append(cycle, record.truth.cycles.get(i))
        for reading in record.readings:
            w.add_reading(reading)
        w.add_events(record.events)
        w.close(record.stop.exit_status, record.stop.reason)
    assert read_record(tmp_path / "inc.h5") == record


# --------------------------------------------------------------------------- damaged files

def test_missing_and_non_hdf5_files(tmp_path):
    with pytest.raises(RecordError, match="no such file") as info:
        read_record(tmp_path / "absent.h5")
    assert "absent.h5" in str(info.value) and isinstance(info.value, VirtualLabError)
    (tmp_path / "text.h5").write_text("not hdf5")
    with pytest.raises(RecordError, match="not a readable HDF5 file"):
        read_record(tmp_path / "text.h5")
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = 1
    with pytest.raises(RecordError, match="not a virtual_lab record"):
        read_record(tmp_path / "other.h5")


@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9])
def test_truncated_file_raises_a_clear_error(record, tmp_path, keep):
    path = write_record(record, tmp_path / "run.h5")
    data = path.read_bytes()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(RecordError) as info:
        read_record(cut)
    assert str(cut) in str(info.value) and "truncated" in str(info.value)


def test_corrupted_header_raises(record, tmp_path):
    path = write_record(record, tmp_path / "run.h5")
    data = bytearray(path.read_bytes())
    data[0:8] = b"\0" * 8
    path.write_bytes(bytes(data))
    with pytest.raises(RecordError, match="run.h5"):
        read_record(path)


def test_corrupted_trace_is_flagged_not_dropped(record, tmp_path):
    path = write_record(record, tmp_path / "run.h5")
    with h5py.File(path, "r") as f:
        offset = f["cycles/000001/traces/load"].id.get_chunk_info(0).byte_offset
    with open(path, "r+b") as fh:
        fh.seek(offset + 64)
        fh.write(b"\x13\x37" * 8)
    back = read_record(path)
    assert len(back.cycles) == len(record.cycles)
    bad = back.cycles[1]
    assert "load" not in bad.traces and "deflection" in bad.traces
    [flag] = bad.flags_for("load")
    assert flag.startswith("bad_data:load: cycle 1 (repetition 650)") and "unreadable" in flag
    assert back.cycles[0] == record.cycles[0] and back.cycles[4] == record.cycles[4]


def test_low_level_reads_give_what_the_high_level_reads_give(record, tmp_path, monkeypatch):
    """The reader takes a healthy dataset through h5py's low-level calls and anything else through
    the high-level ones, which name the problem; both must read the same record, from a file as
    this writer makes it and from one written otherwise (big-endian float32 and integer arrays,
    fixed-length units text, a corrupted chunk, wrong units)."""
    path = write_record(record, tmp_path / "other.h5")
    with h5py.File(path, "r+") as f:
        load = f["cycles/000000/traces/load"][()]
        del f["cycles/000000/traces/load"]
        f["cycles/000000/traces"].create_dataset("load", data=load.astype(">f4"))
        f["cycles/000000/traces/load"].attrs["units"] = np.bytes_(b"m")
        lines = f["cycles/000003/timing_lines"][()]
        del f["cycles/000003/timing_lines"]
        f["cycles/000003"].create_dataset("timing_lines", data=np.round(lines).astype("<i8"))
        f["cycles/000003/timing_lines"].attrs["units"] = "s"
        f["cycles/000004/traces/deflection"].attrs["units"] = "mm"
        offset = f["cycles/000001/traces/load"].id.get_chunk_info(0).byte_offset
    with open(path, "r+b") as fh:
        fh.seek(offset + 64)
        fh.write(b"\x13\x37" * 8)
    fast = read_record(path)
    monkeypatch.setattr(hdf5_module, "_healthy_array", lambda gid, name, units: None)
    slow = read_record(path)
    assert fast == slow
    assert fast.cycles[0].traces["load"].tobytes() == load.astype(">f4").astype(np.float64).tobytes()
    assert "load" not in fast.cycles[1].traces and "deflection" not in fast.cycles[4].traces
    assert fast.cycles[2] == record.cycles[2]
    assert fast.truth == slow.truth and fast.cycles[4].flags == slow.cycles[4].flags


def test_missing_trace_and_bad_data_are_flagged(record, tmp_path):
    path = write_record(record, tmp_path / "run.h5")
    with h5py.File(path, "r+") as f:
        del f["cycles/000000/traces/deflection"]
        del f["cycles/000004/traces/load"]
        f["cycles/000004/traces"].create_dataset("load", data=np.zeros(7)).attrs["units"] = "m"
        data = f["cycles/000001/traces/deflection"][()]
        data[5] = np.inf
        del f["cycles/000001/traces/deflection"]
        f["cycles/000001/traces"].create_dataset("deflection", data=data).attrs["units"] = "m"
        f["cycles/000000/traces"].create_dataset("pore_pressure", data=np.zeros(200)).attrs["units"] = "m"
    back = read_record(path)
    assert back.cycles[0].flags_for("deflection") == [
        "missing_channel:deflection: cycle 0 (repetition 325): no trace /cycles/000000/traces/deflection in the file"]
    assert "pore_pressure" in back.cycles[0].flagged_channels
    assert "7 samples for 200 sample times" in back.cycles[4].flags_for("load")[0]
    assert "1 non-finite samples" in back.cycles[1].flags_for("deflection")[0]
    assert np.isinf(back.cycles[1].traces["deflection"][5])
    assert back.cycles[2] == record.cycles[2]  # already flagged in the file: no second flag


@pytest.mark.parametrize("damage, where", [
    (lambda f: f.__delitem__("cycles/000002"), "/cycles/000002"),
    (lambda f: f.attrs.__delitem__("n_cycles"), "n_cycles"),
    (lambda f: f.attrs.__setitem__("format_version", "2.0"), "format_version"),
    (lambda f: f["channels/load/calibration"].attrs.__setitem__("sensitivity", -1.0), "/channels/load/calibration"),
    (lambda f: f["channels/load/calibration"].attrs.__setitem__("sensitivity_units", "in/lb"),
     "/channels/load/calibration"),
    (lambda f: f.__delitem__("start"), "/start"),
    (lambda f: f["start"].attrs.__setitem__("metadata_json", "{oops"), "metadata_json"),
    (lambda f: f.__delitem__("readings/label"), "/readings/label"),
])
def test_structural_damage_names_file_and_place(record, tmp_path, damage, where):
    path = write_record(record, tmp_path / "run.h5")
    with h5py.File(path, "r+") as f:
        damage(f)
    with pytest.raises(RecordError) as info:
        read_record(path)
    assert str(path) in str(info.value) and where in str(info.value)


def test_damaged_truth_is_flagged_on_its_cycle(record, tmp_path):
    path = write_record(record, tmp_path / "run.h5")
    with h5py.File(path, "r+") as f:
        del f["truth/cycles/000003/sigma1"]
    back = read_record(path)
    assert 3 not in back.truth.cycles and 0 in back.truth.cycles
    assert back.cycles[3].flags_for("truth.sigma1")[0].startswith("bad_data:truth.sigma1: cycle 3")


def _numbers(obj):
    """The numbers of a model object, text left out (see the test below)."""
    if dataclasses.is_dataclass(obj):
        return tuple(_numbers(getattr(obj, f.name)) for f in dataclasses.fields(obj))
    if isinstance(obj, dict):
        return tuple(_numbers(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return tuple(_numbers(v) for v in obj)
    if isinstance(obj, np.ndarray):
        return obj.tobytes()
    return None if isinstance(obj, str) else obj


def test_random_damage_is_reported_never_silent(record, tmp_path):
    """Bytes overwritten anywhere: a RecordError, or a record whose every numeric difference is flagged.

    Fixed seed; 60 damaged copies. Checksummed metadata (HDF5 >= 1.10 formats), Fletcher-32 on
    the arrays, NaN fill values and a UTF-8 check on text are what make this hold. Free text
    (labels, rig text, JSON metadata) lives in HDF5's global heap, which has no checksum: a damaged
    byte there that still decodes is not detected, so text is left out of the comparison
    (docs/records.md, "Reading and damaged files"). RECORDS_DAMAGE_SEED=<n> explores other seeds.
    """
    data = write_record(record, tmp_path / "run.h5").read_bytes()
    rng = np.random.default_rng(int(os.environ.get("RECORDS_DAMAGE_SEED", "2024")))
    outcomes = {"error": 0, "flagged": 0, "equal": 0}
    for trial in range(60):
        damaged = bytearray(data)
        for pos in rng.integers(0, len(data), size=rng.integers(1, 5)):
            damaged[pos] = int(rng.integers(0, 256))
        path = tmp_path / f"damaged{trial}.h5"
        path.write_bytes(bytes(damaged))
        try:
            back = read_record(path)
        except RecordError as exc:
            assert str(path) in str(exc)
            outcomes["error"] += 1
            continue
        for name in ("start", "channels", "readings", "events", "stop"):
            assert _numbers(getattr(back, name)) == _numbers(getattr(record, name)), (trial, name)
        for i, (got, ref) in enumerate(zip(back.cycles, record.cycles, strict=True)):
            new_flags = [parse_flag(f) for f in got.flags if f not in ref.flags]
            flagged = {p[1] for p in new_flags if p is not None}
            assert got.repetition == ref.repetition, (trial, i)
            for k in ("time", "timing_lines"):
                assert k in flagged or arrays_identical(getattr(got, k), getattr(ref, k)), (trial, i, k)
            for k, v in ref.traces.items():
                assert k in flagged or arrays_identical(got.traces[k], v), (trial, i, k)
            if i in record.truth.cycles and back.truth.cycles.get(i) != record.truth.cycles[i]:
                assert any(c.startswith("truth.") for c in flagged), (trial, i)
        outcomes["flagged" if back != record else "equal"] += 1
    assert outcomes["error"] and outcomes["flagged"]


def test_writer_flushes_at_most_every_interval_and_always_first_and_last(record, tmp_path, monkeypatch):
    """fsync_interval: the first and the closing snapshots are flushed, the others only when the
    interval has passed since the last flush; the bytes published do not depend on it."""
    clock = [100.0]
    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(hdf5_module.time, "monotonic", lambda: clock[0])

    def counting(fd):
        synced.append(clock[0])
        return real_fsync(fd)

    monkeypatch.setattr(hdf5_module.os, "fsync", counting)
    images = {}
    for interval in (0.0, 2.0):
        synced.clear()
        path = tmp_path / f"sync-{interval}.h5"
        w = RecordWriter(path, *_parts(record), fsync_interval=interval)  # t = 100: flushed (2 fsyncs)
        for t, cycle in zip((100.5, 101.0, 102.5, 103.0), record.cycles):
            clock[0] = t
            w.append(cycle)
        clock[0] = 103.1
        w.close()
        images[interval] = read_record(path)
        if interval == 0.0:
            assert synced == [100.0] * 2 + [100.5] * 2 + [101.0] * 2 + [102.5] * 2 + [103.0] * 2 + [103.1] * 2
        else:  # 100.5 and 101.0 within 2 s of 100; 102.5 is due; 103.0 within 2 s of it; the close
            assert synced == [100.0] * 2 + [102.5] * 2 + [103.1] * 2
        clock[0] = 100.0
    assert images[0.0] == images[2.0]
    synced.clear()
    with RecordWriter(tmp_path / "nosync.h5", *_parts(record), fsync=False) as w:
        w.append(record.cycles[0])
    assert synced == []


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), True, "2"])
def test_writer_refuses_a_bad_fsync_interval(record, tmp_path, bad):
    with pytest.raises(InputError, match="fsync_interval"):
        RecordWriter(tmp_path / "bad.h5", *_parts(record), fsync_interval=bad)
    assert not (tmp_path / "bad.h5").exists()
