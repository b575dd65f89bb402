"""Unit tests of virtual_lab.hardware.reader (reading resolution, reader error, null reader)."""

import math

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.galvanometer import Galvanometer, IdealGalvanometer
from virtual_lab.hardware.reader import IdealReader, Reader, ReaderParams
from virtual_lab.hardware.visicorder import INCH, Channel, Visicorder, VisicorderParams

Q = 0.01 * INCH


@pytest.fixture(scope="module")
def record():
    v = Visicorder({1: Channel(Galvanometer(), zero_position=1.234567 * INCH),
                    4: Channel(IdealGalvanometer(0.02), zero_position=5.0 * INCH)})
    t = np.arange(20001) * 1e-4
    u1 = 1.7 * np.sin(2 * math.pi * 0.5 * t)
    u4 = np.where((t > 0.1) & (t < 0.3), 1.0, 0.0) * np.sin(math.pi * (t - 0.1) / 0.2) ** 2
    return v.record(t, {1: u1, 4: u4})


def test_default_resolution_is_a_hundredth_inch():
    assert ReaderParams().resolution == pytest.approx(0.254e-3, rel=1e-15)


def test_readings_are_quantised_from_the_zero(record):
    read = Reader().read(record)
    assert set(read) == {1, 4}
    for n, r in read.items():
        zero = record.zero_positions[n]
        assert np.array_equal(r.time, record.timing_lines)
        steps = (r.position - zero) / Q
        assert np.max(np.abs(steps - np.rint(steps))) < 1e-9
        assert np.array_equal(r.deflection, r.counts * Q)
        assert r.counts.dtype == np.int64
        true = np.interp(r.time, record.time, record.traces[n])
        assert np.max(np.abs(r.position - true)) <= Q / 2 * (1 + 1e-9)
        assert not r.off_paper.any()


def test_reading_at_a_pitch_along_the_paper(record):
    pitch = 0.05 * INCH
    r = Reader(pitch=pitch).read(record, channels=[4])[4]
    n = int(np.floor(record.paper_length / pitch + 1e-9))
    assert r.time.size == n + 1
    assert np.allclose(r.along, pitch * np.arange(n + 1), rtol=0, atol=1e-12)
    assert np.allclose(r.time, r.along / record.paper_speed, rtol=0, atol=1e-12)


def test_seeded_reader_error_is_bit_identical(record):
    reader = Reader(error_sigma=0.2e-3)
    a = reader.read(record, rng=1234)
    b = reader.read(record, rng=np.random.default_rng(1234))
    c = reader.read(record, rng=1235)
    for n in a:
        assert np.array_equal(a[n].position, b[n].position)
        assert np.array_equal(a[n].counts, b[n].counts)
    assert not np.array_equal(a[1].counts, c[1].counts)
    # the error is there and of the right size: sd ~ sqrt(sigma^2 + q^2/12)
    true = np.interp(a[1].time, record.time, record.traces[1])
    e = a[1].position - true
    assert 0.15e-3 < e.std() < 0.3e-3
    assert abs(e.mean()) < 0.1e-3


def test_reader_error_needs_a_generator(record):
    with pytest.raises(InputError) as info:
        Reader(error_sigma=1e-4).read(record)
    assert info.value.field == "rng"


def test_clipped_trace_is_flagged():
    v = Visicorder({2: Channel(IdealGalvanometer(0.01), zero_position=0.1)}, VisicorderParams())
    t = np.arange(1001) * 1e-3
    rec = v.record(t, {2: np.where(t > 0.5, 15.0, 0.0)})  # 0.25 m: beyond the 8-in paper
    r = Reader().read(rec)[2]
    assert np.array_equal(r.off_paper, r.time > 0.5)
    assert np.all(r.position[r.off_paper] <= rec.paper_width + Q / 2)


def test_ideal_reader_reads_every_sample_exactly(record):
    read = IdealReader().read(record)
    for n, r in read.items():
        assert np.array_equal(r.time, record.time)
        assert np.array_equal(r.position, record.traces[n])
        assert np.array_equal(r.deflection, record.traces[n] - record.zero_positions[n])
        assert r.counts is None and r.resolution == 0.0


def test_bad_read_arguments(record):
    with pytest.raises(InputError) as info:
        Reader().read(record, channels=[7])
    assert info.value.field == "channels"
    with pytest.raises(InputError) as info:
        Reader().read({"not": "a record"})
    assert info.value.field == "record"
    with pytest.raises(InputError) as info:
        Reader(speed=3)
    assert info.value.field == "speed"
