"""The protocol parser: the shipped protocols, their schedules, and the answers to bad input.

Sources of the numbers checked here:

* TTI Research Report 99-1 (1966), Chapter IV "Repetitive Testing Procedures": 3.0 psi seating
  with the drainage ports open; 0.2 s load, 1.8 s rest; height and volume readings at 1, 5,
  10, 20, 40, 80, 160, 325, 650, 1300, 2500, 5000, 10 000 repetitions "etc."; dynamic records
  from 325 repetitions on; until 5 % strain or "three weeks to one month"; finally the
  confining pressure at 30 psi, then reduced in 5 psi decrements with a record after about 50
  stabilising repetitions.
* AASHTO T 307-99, Table 1 (base/subbase) and Table 2 (subgrade): confining pressure, cyclic
  stress (0.9 x maximum axial stress) and contact stress (0.1 x maximum), psi; conditioning
  (sequence 0) 500-1000 repetitions, sequences 1-15 of 100 repetitions; haversine pulse of
  0.1 s followed by a 0.9 s rest; the resilient modulus from the average of the last five
  cycles of each sequence.

Stresses are compared in Pa with 1 psi = 6894.757293168 Pa (NIST SP 811); a value written in
psi in the file goes through one multiplication, so the tolerance is a few ulps (rel 1e-12).
"""

import dataclasses
import math
import re
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from virtual_lab.errors import InputError
from virtual_lab.protocols.parser import ProtocolError, load_protocol, parse_protocol
from virtual_lab.protocols.steps import Confine, Load, Protocol, Schedule, Seat, SpecimenStep, StepDown, Warmup
from virtual_lab.protocols.summary import describe

ROOT = Path(__file__).resolve().parents[3]
PROTOCOLS = ROOT / "protocols"
SHIPPED = ("aashto_t307_base", "aashto_t307_subgrade", "dem_lattice_surrogate", "parametric_factorials",
           "tti_1966_repetitive", "tti_1966_stepdown")
PSI = 6894.757293168  # [Pa]
DAY = 86400.0  # [s]
REL = 1e-12

#: Report 99-1 Ch. IV: the readings listed, then "etc." (the engine doubles the last one)
READS_1966 = (1, 5, 10, 20, 40, 80, 160, 325, 650, 1300, 2500, 5000, 10000)

#: AASHTO T 307-99 Table 1, base/subbase: sequence -> (confining, cyclic, contact) [psi]
T307_BASE = {
    0: (15, 13.5, 1.5), 1: (3, 2.7, 0.3), 2: (3, 5.4, 0.6), 3: (3, 8.1, 0.9), 4: (5, 4.5, 0.5),
    5: (5, 9.0, 1.0), 6: (5, 13.5, 1.5), 7: (10, 9.0, 1.0), 8: (10, 18.0, 2.0), 9: (10, 27.0, 3.0),
    10: (15, 9.0, 1.0), 11: (15, 13.5, 1.5), 12: (15, 27.0, 3.0), 13: (20, 13.5, 1.5),
    14: (20, 18.0, 2.0), 15: (20, 36.0, 4.0),
}
#: AASHTO T 307-99 Table 2, subgrade soils: sequence -> (confining, cyclic, contact) [psi]
T307_SUBGRADE = {
    0: (6, 3.6, 0.4), 1: (6, 1.8, 0.2), 2: (6, 3.6, 0.4), 3: (6, 5.4, 0.6), 4: (6, 7.2, 0.8),
    5: (6, 9.0, 1.0), 6: (4, 1.8, 0.2), 7: (4, 3.6, 0.4), 8: (4, 5.4, 0.6), 9: (4, 7.2, 0.8),
    10: (4, 9.0, 1.0), 11: (2, 1.8, 0.2), 12: (2, 3.6, 0.4), 13: (2, 5.4, 0.6), 14: (2, 7.2, 0.8),
    15: (2, 9.0, 1.0),
}


def shipped(name):
    return load_protocol(PROTOCOLS / f"{name}.protocol")


def only(steps, kind):
    return [s for s in steps if isinstance(s, kind)]


# ----------------------------------------------------------------------------- every shipped file
def test_the_shipped_set():
    assert sorted(p.stem for p in PROTOCOLS.glob("*.protocol")) == sorted(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_protocol_parses(name):
    path = PROTOCOLS / f"{name}.protocol"
    proto = load_protocol(path)
    assert isinstance(proto, Protocol) and proto.name == name and proto.path == str(path)
    assert proto.text == path.read_text(encoding="utf-8")
    assert proto.steps and all(s.line >= 1 for s in proto.steps)
    # each step points at a line of the file that names it (a sequence also sets sigma3 there)
    lines = proto.text.splitlines()
    for s in proto.steps:
        first = lines[s.line - 1].split()[0]
        assert first == s.kind or (first == "sequence" and s.kind in ("confine", "load")), (s, first)
    rows = describe(proto)
    assert len(rows) == len(proto.steps)
    assert all(math.isfinite(r["duration [s]"]) and r["duration [s]"] >= 0 for r in rows)
    # immutable: parsed once, never changed
    with pytest.raises(dataclasses.FrozenInstanceError):
        proto.steps[0].line = 99
    with pytest.raises(dataclasses.FrozenInstanceError):
        proto.name = "other"


# ----------------------------------------------------------------------------- the 1966 schedule
def test_1966_repetitive_schedule():
    proto = shipped("tti_1966_repetitive")
    seat, = only(proto.steps, Seat)
    assert seat.sigma3 == pytest.approx(3 * PSI, rel=REL) and seat.air_release
    confine, = only(proto.steps, Confine)
    assert confine.sigma3 == pytest.approx(10 * PSI, rel=REL)
    warm, = only(proto.steps, Warmup)
    assert warm.cycles > 0
    load, = only(proto.steps, Load)
    assert (load.on, load.off, load.shape) == (0.2, 1.8, "square")
    assert load.deviator == pytest.approx(30 * PSI, rel=REL)
    assert load.cycles == 1_000_000
    assert load.stop_strain == pytest.approx(0.05, rel=REL)  # "arbitrary failure (5 percent strain)"
    assert load.max_time == pytest.approx(30 * DAY, rel=REL)  # "three weeks to one month"
    doubled = []
    r = READS_1966[-1] * 2
    while r <= load.cycles:
        doubled.append(r)
        r *= 2
    assert doubled == [20000, 40000, 80000, 160000, 320000, 640000]
    assert load.read_set() == [*READS_1966, *doubled]
    assert load.record_set() == [r for r in load.read_set() if r >= 325]


def test_1966_describe():
    proto = shipped("tti_1966_repetitive")
    rows = {r["line"]: r for r in describe(proto) if r["step"] == "load"}
    load, = only(proto.steps, Load)
    row = rows[load.line]
    assert row["readings"] == 19 and row["recordings"] == 12
    # 2 s per cycle, capped by the 30-day maximum (a million cycles take 23.1 days: no cap)
    assert row["duration [s]"] == pytest.approx(min(load.cycles * 2.0, 30 * DAY), rel=REL)
    assert "30 psi" in row["detail"] and "5 % strain" in row["detail"] and "30 days" in row["detail"]


@pytest.mark.parametrize("cycles, days", [(100, 200 / DAY), (1_000_000, 2e6 / DAY), (2_000_000, 30.0)])
def test_1966_duration_capped_by_max_time(cycles, days):
    text = (PROTOCOLS / "tti_1966_repetitive.protocol").read_text(encoding="utf-8")
    assert text.count("cycles=1000000") == 1
    proto = parse_protocol(text.replace("cycles=1000000", f"cycles={cycles}"), "cut.protocol")
    load_row, = [r for r in describe(proto) if r["step"] == "load"]
    assert load_row["duration [s]"] == pytest.approx(days * DAY, rel=REL)


def test_1966_stepdown():
    proto = shipped("tti_1966_stepdown")
    sd, = only(proto.steps, StepDown)
    assert [x / PSI for x in sd.levels()] == pytest.approx([30, 25, 20, 15, 10, 5], rel=REL)
    assert sd.cycles == 50  # "a stabilization period of approximately 50 repetitions"
    row, = [r for r in describe(proto) if r["step"] == "stepdown"]
    assert row["recordings"] == row["readings"] == 6
    assert row["duration [s]"] == pytest.approx(6 * 50 * 2.0, rel=REL)


# ----------------------------------------------------------------------------- AASHTO T 307
@pytest.mark.parametrize("name, table", [("aashto_t307_base", T307_BASE), ("aashto_t307_subgrade", T307_SUBGRADE)])
def test_t307_sequences(name, table):
    proto = shipped(name)
    loads = only(proto.steps, Load)
    assert [s.label for s in loads] == [f"sequence {k}" for k in range(16)]  # conditioning + exactly 15
    confines = {s.line: s for s in only(proto.steps, Confine)}
    for k, load in enumerate(loads):
        s3, cyclic, contact = table[k]
        assert confines[load.line].sigma3 == pytest.approx(s3 * PSI, rel=REL), k
        assert load.deviator == pytest.approx(cyclic * PSI, rel=REL), k
        assert load.contact == pytest.approx(contact * PSI, rel=REL), k
        assert (load.shape, load.on, load.off) == ("haversine", 0.1, 0.9), k
        if k == 0:
            assert 500 <= load.cycles <= 1000 and load.record_set() == []
        else:
            assert load.cycles == 100 and load.record_set() == [96, 97, 98, 99, 100], k
    assert sum(r["recordings"] for r in describe(proto)) == 75


@pytest.mark.parametrize("name, seq, expected", [
    # spot checks against the printed tables: (confining, cyclic, contact) [psi]
    ("aashto_t307_base", 1, (3, 2.7, 0.3)), ("aashto_t307_base", 9, (10, 27, 3)), ("aashto_t307_base", 15, (20, 36, 4)),
    ("aashto_t307_subgrade", 1, (6, 1.8, 0.2)), ("aashto_t307_subgrade", 9, (4, 7.2, 0.8)),
    ("aashto_t307_subgrade", 15, (2, 9.0, 1.0)),
])
def test_t307_spot_checks(name, seq, expected):
    proto = shipped(name)
    load, = [s for s in only(proto.steps, Load) if s.label == f"sequence {seq}"]
    confine, = [s for s in only(proto.steps, Confine) if s.line == load.line]
    got = (confine.sigma3 / PSI, load.deviator / PSI, load.contact / PSI)
    assert got == pytest.approx(expected, rel=REL)
    # the maximum axial stress of the table is cyclic + contact = cyclic / 0.9
    assert (load.deviator + load.contact) * 0.9 == pytest.approx(load.deviator, rel=1e-9)


# ----------------------------------------------------------------------------- units and schedules
def test_units_at_parse_time():
    proto = parse_protocol(
        'specimen array=fcc modulus="68.95 GPa" radius="2.54 mm"\n'
        'confine sigma3="68.94757 kPa"\n'
        'load deviator=30 on="200 ms" off="1.8 s" stop_strain=0.05 max_time="30 day" cycles=3\n'
        'load deviator="30 psi" stop_strain="5 %"\n', "u.protocol")
    sp, = only(proto.steps, SpecimenStep)
    assert sp.modulus == pytest.approx(68.95e9, rel=REL) and sp.radius == pytest.approx(2.54e-3, rel=REL)
    assert only(proto.steps, Confine)[0].sigma3 == pytest.approx(68947.57, rel=REL)
    a, b = only(proto.steps, Load)
    # a bare number is psi; "30 psi" goes through pint (the two may differ in the last bit)
    assert a.deviator == pytest.approx(30 * PSI, rel=REL) and b.deviator == pytest.approx(30 * PSI, rel=REL)
    assert (a.on, a.off) == pytest.approx((0.2, 1.8), rel=REL)
    assert a.stop_strain == pytest.approx(0.05, rel=REL) and b.stop_strain == pytest.approx(0.05, rel=REL)
    assert a.max_time == pytest.approx(30 * DAY, rel=REL)
    # defaults: 0.2 s / 1.8 s square pulses for load, 0.1 s / 0.9 s haversine for sequence
    assert (b.on, b.off, b.shape, b.cycles) == (0.2, 1.8, "square", 1)
    seq = only(parse_protocol('sequence deviator=2.7', "s.protocol").steps, Load)[0]
    assert (seq.on, seq.off, seq.shape) == (0.1, 0.9, "haversine")


def test_record_schedules():
    p = parse_protocol("load deviator=1 cycles=100 read=1,5,10,doubling record=from:10\n"
                       "load deviator=1 cycles=100 record=last:5\n"
                       "load deviator=1 cycles=100 record=last\n"
                       "load deviator=1 cycles=100 read=1,50 record=none\n"
                       "load deviator=1 cycles=3 record=last:5\n", "r.protocol")
    a, b, c, d, e = only(p.steps, Load)
    assert a.read_set() == [1, 5, 10, 20, 40, 80] and a.record_set() == [10, 20, 40, 80]
    assert b.record_set() == [96, 97, 98, 99, 100] and b.read_set() == []
    assert c.record_set() == [100]
    assert d.read_set() == [1, 50] and d.record_set() == []
    assert e.record_set() == [1, 2, 3]


@given(st.lists(st.integers(1, 10**6), min_size=1, max_size=12, unique=True), st.integers(1, 10**7))
def test_doubling_schedule(explicit, cycles):
    explicit = sorted(explicit)
    reads = Schedule(explicit=tuple(explicit), doubling=True).reads(cycles)
    assert reads == sorted(set(reads)) and all(1 <= r <= cycles for r in reads)
    assert [r for r in reads if r <= explicit[-1]] == [r for r in explicit if r <= cycles]
    later = [r for r in reads if r > explicit[-1]]
    assert later == [explicit[-1] * 2**k for k in range(1, len(later) + 1)]
    assert explicit[-1] * 2 ** (len(later) + 1) > cycles


# ----------------------------------------------------------------------------- bad input
GOOD_HEAD = ('# a protocol with an error on line 4\n'
             'specimen array=fcc friction=0.5\n'
             '\n')
LOAD = 'load deviator="30 psi" cycles=10'

BAD = [
    # (id, bad line, field after "<path>:4", a word of the allowed text)
    ("unknown step", "squash deviator=1", "", "a step among"),
    ("unknown option", f"{LOAD} colour=red", ": load.colour", "no option 'colour'"),
    ("negative pressure", 'confine sigma3="-5 psi"', ": confine.sigma3", "stress between"),
    ("negative deviator", 'load deviator="-5 psi"', ": load.deviator", "stress between"),
    ("absurd pressure", 'confine sigma3="1e9 psi"', ": confine.sigma3", "stress between"),
    ("absurd deviator", 'load deviator="1e9 psi"', ": load.deviator", "stress between"),
    ("decreasing reads", f"{LOAD} read=5,1", ": load.read", "increasing"),
    ("record from:x", f"{LOAD} record=from:x", ": load.record", "from:N"),
    ("stress in inches", 'load deviator="30 in"', ": load.deviator", "stress"),
    ("time in psi", f'{LOAD} on="0.2 psi"', ": load.on", "a time"),
    ("strain in psi", f'{LOAD} stop_strain="5 psi"', ": load.stop_strain", "a strain"),
    ("radius in psi", 'specimen radius="3 psi"', ": specimen.radius", "length"),
    ("missing deviator", "load cycles=10", ": load.deviator", "required"),
    ("missing sigma3", "confine", ": confine.sigma3", "required"),
    ("missing stepdown to", 'stepdown from=30 by=5 deviator=20', ": stepdown.to", "required"),
    ("unbalanced quotes", 'load deviator="30 psi cycles=10', "", "No closing quotation"),
    ("no value", "load deviator", ": load", "key=value"),
    ("option twice", "load deviator=1 deviator=2", ": load.deviator", "each option once"),
    ("zero cycles", "load deviator=1 cycles=0", ": load.cycles", "an integer"),
    ("fractional cycles", "load deviator=1 cycles=2.5", ": load.cycles", "an integer"),
    ("nan", "load deviator=nan", ": load.deviator", "finite"),
    ("unknown shape", f"{LOAD} shape=triangle", ": load.shape", "square, haversine"),
    ("unknown array", "specimen array=hexagonal", ": specimen.array", "fcc"),
    # a unit without its number (issue 13 item 10): pint alone reads "psi" as 1 psi
    ("pressure without a number", "confine sigma3=psi", ": confine.sigma3", "a finite number"),
    ("deviator without a number", 'load deviator="ksi"', ": load.deviator", "a finite number"),
    ("time without a number", f"{LOAD} on=s", ": load.on", "a time"),
    ("strain without a number", f"{LOAD} stop_strain=%", ": load.stop_strain", "a strain"),
    ("stepdown upwards", "stepdown from=5 to=30 by=5 deviator=20", ": stepdown.to", "below"),
]


@pytest.mark.parametrize("bad, field, allowed", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_names_file_line_and_key(bad, field, allowed):
    text = GOOD_HEAD + bad + "\n" + LOAD + "\n"
    with pytest.raises(ProtocolError) as info:
        parse_protocol(text, "bad.protocol")
    exc = info.value
    assert isinstance(exc, InputError)  # the CLI answers it with exit status 2
    assert exc.field == "bad.protocol:4" + field
    message = str(exc)
    assert "\n" not in message and message.startswith("bad.protocol:4")
    assert allowed in message


def test_error_names_the_file_path(tmp_path):
    path = tmp_path / "mine.protocol"
    path.write_text(GOOD_HEAD + "load deviator=-5\n", encoding="utf-8")
    with pytest.raises(ProtocolError) as info:
        load_protocol(path)
    assert info.value.field == f"{path}:4: load.deviator"


def test_missing_file():
    with pytest.raises(InputError) as info:
        load_protocol(PROTOCOLS / "no-such.protocol")
    assert "\n" not in str(info.value) and "no-such.protocol" in str(info.value)


@pytest.mark.parametrize("text", ["", "# only comments\n\n", 'specimen array=fcc\nseat\nconfine sigma3=10\nwarmup cycles=5\n'])
def test_no_loading(text):
    with pytest.raises(ProtocolError) as info:
        parse_protocol(text, "idle.protocol")
    m = re.fullmatch(r"idle\.protocol:(\d+)", info.value.field)
    assert m and 1 <= int(m[1]) <= max(1, len(text.splitlines()))
    assert "\n" not in str(info.value) and "load" in str(info.value)


# ----------------------------------------------------------------------------- known bugs
def test_factorial_pressures_are_checked():
    with pytest.raises(ProtocolError) as info:
        parse_protocol(GOOD_HEAD + "factorial array=loose-planar test=triaxial modulus=10e6 poisson=0.2 "
                                   "friction=0.2 sigma3=-5,1e9 to=10\n", "f.protocol")
    assert info.value.field == "f.protocol:4: factorial.sigma3"


def test_second_specimen_line_is_refused():
    with pytest.raises(ProtocolError) as info:
        parse_protocol(GOOD_HEAD + "specimen array=fcc friction=0.3\n" + LOAD + "\n", "s.protocol")
    assert info.value.field.startswith("s.protocol:4")


def test_describe_honours_max_time_zero():
    proto = parse_protocol(LOAD + " max_time=0\n", "z.protocol")
    assert describe(proto)[0]["duration [s]"] == 0.0


def test_rest_too_short_for_the_rig():
    with pytest.raises(ProtocolError) as info:
        parse_protocol(GOOD_HEAD + 'load deviator=10 on=0.2 off=0.2 cycles=5 record=last\n', "o.protocol")
    assert info.value.field == "o.protocol:4: load.off"


def test_factorial_proportional_needs_a_ratio():
    with pytest.raises(ProtocolError) as info:
        parse_protocol(GOOD_HEAD + "factorial array=loose-planar test=proportional modulus=10e6 poisson=0.2 "
                                   "friction=0.2 sigma3=10 to=10 steps=5\n", "p.protocol")
    assert info.value.field.startswith("p.protocol:4: factorial")


@pytest.mark.parametrize("data, line", [(GOOD_HEAD.encode() + "load deviator=10 # caf\xe9\n".encode("latin-1"), 4),
                                        (b"\x7fELF\x02\x01\x01\x00\x00\x00\x00\xd0\xff\n", 1),
                                        (GOOD_HEAD.encode() + b"load deviator=10 label=\x00\n", 4)])
def test_a_stray_byte_is_named_with_its_line(tmp_path, data, line):
    """Issue 13 item 8: a non-UTF-8 byte, a binary file or a NUL byte is a ProtocolError naming
    file:line (exit status 2), not a UnicodeDecodeError traceback."""
    path = tmp_path / "stray.protocol"
    path.write_bytes(data)
    with pytest.raises(ProtocolError) as info:
        load_protocol(path)
    assert info.value.field == f"{path}:{line}"
    assert "\n" not in str(info.value) and "byte 0x" in str(info.value)


def test_a_megabyte_garbage_line_is_refused_early_with_an_excerpt(monkeypatch):
    """Issue 13 item 19: a 1 MB line was tokenised by shlex (time quadratic in its length: 26 s)
    and echoed whole; it is refused before tokenising, and the message quotes an excerpt."""
    from virtual_lab.protocols import parser

    calls = []
    real = parser.shlex.split
    monkeypatch.setattr(parser.shlex, "split", lambda *a, **k: calls.append(a) or real(*a, **k))
    with pytest.raises(ProtocolError) as info:
        parse_protocol(GOOD_HEAD + 'load deviator=10 label="' + "x" * 1_000_000 + '"\n', "big.protocol")
    assert info.value.field == "big.protocol:4"
    assert len(calls) == 1  # the specimen line, not the long one
    assert len(str(info.value)) < 300 and "1000025 characters" in str(info.value)
