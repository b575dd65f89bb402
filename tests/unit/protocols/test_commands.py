"""Steps as data that yield commands; the dispatcher over commands; the dry summary of the same
stream (``protocol show``) against what the dispatcher does.

The dispatcher is driven here on a stub rig (counters only, a specimen that is shaken down from
the first cycle), so every shipped protocol's whole command stream can be executed in
milliseconds; tests/integration/test_run.py compares the summary with real runs.  Numbers:
1 psi = lbf/in² = 6894.757293168361 Pa (NIST SP 811, virtual_lab.constants); times and counts are exact in binary floating point
(integers times 2.0 s or 1.0 s), so the comparisons are exact unless said otherwise.
"""

from pathlib import Path

import numpy as np
import pytest

from virtual_lab import constants
from virtual_lab.errors import InputError
from virtual_lab.events import Event
from virtual_lab.protocols.commands import (
    Advance, Emit, FactorialSweep, Pulse, Read, Record, SetConfining, SetContact, SetPermanentLaw, SetPorePressures,
    StartLoading, Stops, Wait,
)
from virtual_lab.protocols.dispatcher import Dispatcher
from virtual_lab.protocols.parser import parse_protocol
from virtual_lab.protocols.program import compile_protocol, confining_by_label
from virtual_lab.protocols.scene import SceneFidelity
from virtual_lab.protocols.steps import Load, Schedule, StepContext
from virtual_lab.protocols.summary import describe, summarise
from virtual_lab.records import Reading
from virtual_lab.specimen.factory import DEFAULT_RADIUS

ROOT = Path(__file__).resolve().parents[3]
SHIPPED = sorted((ROOT / "protocols").glob("*.protocol"))
PSI = constants.PSI  # [Pa] the factor a bare number in a protocol goes through
SPECIMEN = "specimen array=fcc friction=0.5\n"


def commands(text):
    return list(compile_protocol(parse_protocol(SPECIMEN + text, "t.protocol")).commands())


# ----------------------------------------------------------------------------- steps -> commands
def test_settings_yield_one_command_each():
    got = commands('seat sigma3=3 air_release=no\nconfine sigma3=10\nwarmup cycles=300 on=0.2 off=1.8\n'
                   'permanent a=0.0006 b=0.15\npore u_a=2 u_w=1 chi=0.5\nload deviator=30\n')
    assert got[:6] == [
        SetConfining(3 * PSI), Emit(Event("seated", values={"sigma3": 3 * PSI, "air_release": False})),
        SetConfining(10 * PSI), Wait(300 * 2.0), SetPermanentLaw(0.0006, 0.15), SetPorePressures(2 * PSI, 1 * PSI, 0.5)]


def test_load_stream_follows_its_schedules():
    """Cycles with nothing observed are one Advance; each read or recorded repetition (and the
    last) is a cycle of its own followed by its reading."""
    load = Load(7, deviator=30 * PSI, cycles=100, read=Schedule(explicit=(1, 5, 10), doubling=True),
                record=Schedule(record_from=10), stop_strain=0.05, max_time=600.0, contact=PSI, label="rep")
    pulse = Pulse(30 * PSI, 0.2, 1.8, "square")
    assert load.read_set() == [1, 5, 10, 20, 40, 80] and load.record_set() == [10, 20, 40, 80]
    assert list(load.commands(StepContext())) == [
        SetContact(PSI), StartLoading("rep", Stops(0.05, 600.0)),
        Advance(1, pulse, jumpable=False), Read("rep"),
        Advance(3, pulse), Advance(1, pulse, jumpable=False), Read("rep"),
        Advance(4, pulse), Record(pulse, "rep"), Read("rep"),
        Advance(9, pulse), Record(pulse, "rep"), Read("rep"),
        Advance(19, pulse), Record(pulse, "rep"), Read("rep"),
        Advance(39, pulse), Record(pulse, "rep"), Read("rep"),
        Advance(19, pulse), Advance(1, pulse, jumpable=False)]
    n = sum(c.cycles for c in load.commands(StepContext()) if isinstance(c, Advance))
    assert n + len(load.record_set()) == load.cycles


def test_stepdown_is_a_load_step_per_level():
    proto = parse_protocol(SPECIMEN + "stepdown from=30 to=20 by=5 deviator=20 cycles=3\n", "t.protocol")
    step = proto.steps[-1]
    pulse = Pulse(step.deviator, 0.2, 1.8, "square")
    expected = []
    for level, psi in zip(step.levels(), (30, 25, 20)):
        label = f"stepdown {psi} psi"
        expected += [SetConfining(level), SetContact(0.0), StartLoading(label), Advance(2, pulse), Record(pulse, label),
                     Read(label)]
    assert list(compile_protocol(proto).commands()) == expected


def test_labels_unique_by_confining_pressure():
    text = ('confine sigma3=10\nload deviator=10 cycles=2 record=last label="rep"\n'
            'confine sigma3=20\nload deviator=10 cycles=2 record=last label="rep"\nload deviator=1\n')
    got = commands(text)
    assert [c.label for c in got if isinstance(c, Record)] == ["rep (sigma3 10 psi)", "rep (sigma3 20 psi)"]
    assert [c.label for c in got if isinstance(c, StartLoading)][-1] == "load line 6"
    assert confining_by_label(parse_protocol(SPECIMEN + text, "t.protocol")) == {
        "rep (sigma3 10 psi)": 10 * PSI, "rep (sigma3 20 psi)": 20 * PSI, "load line 6": 20 * PSI}


def test_a_load_before_any_confine_runs_at_the_initial_pressure():
    proto = parse_protocol(SPECIMEN + "load deviator=1 label=early\nconfine sigma3=10\n", "t.protocol")
    program = compile_protocol(proto)
    assert program.initial_sigma3 == 10 * PSI  # the rig starts at the first pressure the stream sets
    assert program.confining_by_label == {"early": 10 * PSI}


def test_factorial_is_its_sweep_with_the_radius_of_the_line():
    proto = parse_protocol("factorial array=loose-3d test=triaxial modulus=5e6,10e6 poisson=0.2 friction=0.2,0.4 "
                           "sigma3=5,10,20 to=8\nfactorial array=loose-3d test=triaxial modulus=5e6 poisson=0.2 "
                           'friction=0.2 sigma3=5 to=8 radius="0.2 in"\n', "f.protocol")
    a, b = compile_protocol(proto).commands()
    assert isinstance(a, FactorialSweep) and a.n_curves == 12 and a.radius == DEFAULT_RADIUS
    assert b.radius == pytest.approx(0.2 * 0.0254, rel=1e-12)
    friction, poisson, modulus, sigma3 = a.grid()
    assert friction.size == 12 and set(modulus) == {5e6 * PSI, 10e6 * PSI}
    assert set(sigma3) == {5 * PSI, 10 * PSI, 20 * PSI}
    assert not compile_protocol(proto).needs_rig


def test_factorial_specimen_from_the_factory(monkeypatch):
    seen = []

    def spy(*args, **kwargs):
        seen.append(kwargs)
        return real(*args, **kwargs)

    import virtual_lab.specimen.factory as factory_module

    real = factory_module.make_specimen
    monkeypatch.setattr(factory_module, "make_specimen", spy)
    proto = parse_protocol('factorial array=loose-3d test=triaxial modulus=10e6 poisson=0.2 friction=0.2 sigma3=10 '
                           'to=2 steps=4 radius="0.2 in"\n', "f.protocol")
    d = Dispatcher(compile_protocol(proto), None, None, SceneFidelity())
    d.run()
    assert seen[0]["radius"] == pytest.approx(0.00508, rel=1e-12) and seen[0]["array"] == "loose-3d"
    assert len(d.factorial_rows) == 4 and d.factorial_rows[-1]["dsigma1 [psi]"] == pytest.approx(2.0, rel=1e-12)


def test_stops_cycles_within():
    assert Stops().cycles_within(10**6, 1e9, 2.0) == 10**6
    s = Stops(duration=20.0)
    assert s.cycles_within(100, 0.0, 2.0) == 10  # 10 cycles of 2 s fill 20 s exactly
    assert s.cycles_within(100, 19.0, 2.0) == 0 and s.cycles_within(3, 0.0, 2.0) == 3
    assert Stops(duration=0.0).cycles_within(5, 0.0, 2.0) == 0


# ----------------------------------------------------------------------------- the dry summary
def test_summary_cut_by_max_time():
    """20 s of a 2-s pulse: 10 cycles; the reads at 1 and 5 happen, the record at 50 does not."""
    proto = parse_protocol(SPECIMEN + 'confine sigma3=10\nload deviator=10 cycles=100 max_time="20 s" read=1,5,50 '
                                      'record=50\nstepdown from=30 to=25 by=5 deviator=10 cycles=3\n', "m.protocol")
    rows = describe(proto)
    load, sd = rows[2], rows[3]
    assert (load["duration [s]"], load["repetitions"], load["readings"], load["recordings"]) == (20.0, 10, 2, 0)
    assert (sd["duration [s]"], sd["repetitions"], sd["readings"], sd["recordings"]) == (12.0, 6, 2, 2)


# ----------------------------------------------------------------------------- the dispatcher
class StubRig:
    """Counters of a rig whose specimen repeats its state from the first cycle; ``strain_rate``
    adds that much ε1 per cycle (to reach a stop on strain)."""

    def __init__(self, strain_rate=0.0):
        self.repetition, self.sigma3, self.contact, self.events = 0, 0.0, 0.0, []
        self.strain_rate, self.calls = strain_rate, []

    def set_confining(self, sigma3):
        self.sigma3 = sigma3
        return True

    def set_contact(self, contact):
        self.contact = contact
        return True

    def set_permanent_law(self, a, b):
        pass

    def use_surrogate(self, on):  # the specimen has no surrogate (Rig.use_surrogate)
        return True

    def specimen_events(self):  # nor events of its own (Rig.specimen_events)
        return []

    def set_pore_pressures(self, u_a, u_w, chi):
        pass

    def strain(self):
        return self.strain_rate * self.repetition, 0.0

    def take_reading(self, label=""):
        return Reading(self.repetition, label=label)

    def state_key(self):
        return np.ones(2)

    def advance(self, deviator, n=1):
        self.calls.append(("advance", n))
        self.repetition += n
        return n

    def jump(self, n):
        self.calls.append(("jump", n))
        self.repetition += n

    def record_cycle(self, deviator, record=True, on_time=None, off_time=None, shape="square", label=None):
        self.calls.append(("record" if record else "pulse", 1))
        self.repetition += 1

        class Result:
            events, failed, cycle, truth = [], False, None, None

        return Result()


class CountingSink:
    def __init__(self):
        self.n_cycles, self.readings, self.reading_follows = 0, [], []

    def cycle(self, cycle, truth, events=(), reading_follows=False):
        self.n_cycles += 1
        self.reading_follows.append(reading_follows)
        return False

    def reading(self, reading, events=()):
        self.readings.append(reading)


@pytest.fixture
def stub_readings(monkeypatch):
    """Factorial sweeps (specimen curves, no rig, no time) not computed."""
    monkeypatch.setattr(Dispatcher, "factorial", lambda self, sweep: None)


def shipped(path, policy):
    """The shipped protocol; for ``full`` (every cycle simulated, one Python call each on the
    stub) the 1966 test's million cycles cut to 20 000, same schedule."""
    text = path.read_text(encoding="utf-8")
    if policy == "full":
        text = text.replace("cycles=1000000", "cycles=20000")
    return parse_protocol(text, str(path))


def dispatch(proto, policy="auto", rig=None):
    rig = rig or StubRig()
    sink = CountingSink()
    d = Dispatcher(compile_protocol(proto), rig, sink, SceneFidelity.for_policy(policy))
    d.run()
    return d, sink, rig


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
@pytest.mark.parametrize("policy", ["auto", "full"])
def test_summary_agrees_with_the_dispatcher(path, policy, stub_readings):
    proto = shipped(path, policy)
    summary = summarise(compile_protocol(proto))
    d, sink, rig = dispatch(proto, policy)
    assert d.status == "success"
    assert (d.time, d.repetitions, sink.n_cycles, len(sink.readings)) == (
        summary.duration, summary.repetitions, summary.recordings, summary.readings)
    assert rig.repetition == summary.repetitions
    jumped = sum(n for kind, n in rig.calls if kind == "jump")
    if policy == "full":  # every cycle simulated through the pulse, none jumped
        assert jumped == 0 and {kind for kind, _ in rig.calls} <= {"pulse", "record"}
    elif summary.repetitions > 100_000:  # the 1966 test: shaken down from the start, jumped
        assert jumped > 0.99 * summary.repetitions


def test_dispatcher_jumps_only_what_is_unobserved(stub_readings):
    """A shaken-down specimen (its state repeats on two consecutive cycles) is jumped up to the
    cycle before each observation; that cycle and the observed one are simulated, and after a
    record shakedown is detected afresh."""
    proto = parse_protocol(SPECIMEN + "load deviator=10 cycles=40 read=10,20 record=20\n", "j.protocol")
    d, sink, rig = dispatch(proto)
    assert rig.calls == [("advance", 1)] * 3 + [("jump", 6), ("advance", 1), ("jump", 9), ("record", 1)] + [
        ("advance", 1)] * 3 + [("jump", 16), ("advance", 1)]
    assert [r.repetition for r in sink.readings] == [10, 20]


def test_dispatcher_says_when_a_reading_follows_a_record(stub_readings):
    """A recorded cycle with a reading right after it is told so (the run file publishes the two
    as one snapshot); a record comes with its reading, so a record without one is only a command
    executed on its own."""
    proto = parse_protocol(SPECIMEN + "load deviator=10 cycles=40 read=10 record=20,30\n"
                                      "load deviator=10 cycles=5 read=2 record=1,2\n", "r.protocol")
    program = compile_protocol(proto)
    d, sink, rig = dispatch(proto)
    assert sink.reading_follows == [True] * 4
    assert [r.repetition for r in sink.readings] == [10, 20, 30, 41, 42]
    record = next(c for block in program.steps for c in block.commands if isinstance(c, Record))
    sink = CountingSink()
    Dispatcher(program, StubRig(), sink, SceneFidelity()).execute(record)
    assert sink.reading_follows == [False] and sink.readings == []


def test_stop_on_strain_ends_the_step_not_the_protocol(stub_readings):
    proto = parse_protocol(SPECIMEN + 'load deviator=10 cycles=1000 read=1,2,doubling stop_strain="5 %"\n'
                                      "load deviator=10 cycles=3 record=last label=after\n", "s.protocol")
    d, sink, rig = dispatch(proto, rig=StubRig(strain_rate=1e-3))
    # the reads at 1, 2, 4, ..., 32 are taken; the jump from 33 to 63 passes 5 % (at 1e-3 a
    # cycle): the stop's own reading at 63; the rest of the step is skipped, the next step runs
    labels = [r.label for r in sink.readings]
    assert labels == ["load line 2"] * 6 + ["arbitrary failure", "after"]
    assert sink.readings[6].repetition == 63 and d.status == "success" and "5 % strain" in d.reason
    assert [e.kind for e in d.all_events] == ["arbitrary_failure"] and rig.repetition == 66


def test_unknown_command_is_refused():
    d = Dispatcher(compile_protocol(parse_protocol(SPECIMEN + "load deviator=1\n", "u.protocol")), StubRig(),
                   CountingSink(), SceneFidelity())
    with pytest.raises(TypeError, match="not a protocol command"):
        d.execute("load deviator=1")


def test_scene_policy_is_checked():
    with pytest.raises(InputError) as info:
        SceneFidelity.for_policy("fast")
    assert info.value.field == "--fidelity" and "auto or full" in str(info.value)
