"""``virtual-lab run`` and ``virtual-lab protocol show``, end to end.

Small protocols are written to tmp_path and run through ``virtual_lab.cli.main`` in-process;
one subprocess (``python -m virtual_lab run ... --quiet``) is killed with SIGKILL mid-way and
the run is resumed. Cost: on rigs/ideal.toml a recorded 2-s cycle takes about 0.1 s and an
unrecorded one under a millisecond (specimen only); the realistic rig rigs/tti-1966.toml
costs more per cycle (its hydraulic ODE), so it is used only where noise or the piston
matters, for two recorded cycles. Short cycles (0.2 s load, 0.3 s rest) keep the
recorded traces small where the test does not need the 1966 timing. The whole file runs in
20-35 s on a 2-core machine. The bugs these tests found are fixed; the tests stay as
regression tests.

Physics used for expectations:

* the face-centred cubic array (consistent formulation) slides as a mechanism at
  σ1/σ3 = 2(1 + f)/(1 − f), 6 for f = 0.5 (protocols/tti_1966_repetitive.protocol;
  ``virtual-lab curve --array fcc ... --friction 0.5`` reports collapse at σ1 = 60 psi for
  σ3 = 10 psi);
* Mindlin–Deresiewicz contacts follow Masing's rules: a cycle that regains the largest
  earlier peak wipes out the memory of smaller ones, so two histories that differ only in
  the peaks of earlier, smaller cycles reach the same state at the next largest peak.

Units: NIST SP 811, 1 psi = 6894.757293168 Pa, 1 in = 0.0254 m, 1 lbf = 4.4482216152605 N.
"""

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import virtual_lab
from virtual_lab.cli import main
from virtual_lab.errors import VirtualLabError
from virtual_lab.protocols.parser import load_protocol
from virtual_lab.records import Record, Truth, arrays_identical, read_record, write_record

ROOT = Path(__file__).resolve().parents[2]
IDEAL = ROOT / "rigs" / "ideal.toml"
TTI = ROOT / "rigs" / "tti-1966.toml"
PSI = 6894.757293168  # [Pa]
IN = 0.0254  # [m]
LBF = 4.4482216152605  # [N]
H0 = 12 * IN  # [m] specimen height of both rigs (Ch IV "Preparation for Repetitive Loading Specimens")
AREA = math.pi * (6 * IN) ** 2 / 4  # [m^2] 6-in diameter specimen
TRUTH_FIELDS = ("force", "sigma1", "sigma3", "eps1", "eps3", "head_movement")

SPECIMEN = 'specimen array=fcc formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5 radius="0.1 in"\n'


def protocol(tmp_path, body, name="short", specimen=SPECIMEN):
    path = tmp_path / f"{name}.protocol"
    path.write_text("# written by tests/integration/test_run.py\n" + specimen + body, encoding="utf-8")
    return path


def run(path, out, *extra, rig=IDEAL, seed=7):
    return main(["run", str(path), "--rig", str(rig), "--out", str(out), "--seed", str(seed), "--quiet", *extra])


def ran(tmp_path, body, name):
    """The run file of the test specimen then ``body`` (protocol ``name``) on the ideal rig."""
    assert run(protocol(tmp_path, body, name), tmp_path / f"{name}.h5") == 0
    return read_record(tmp_path / f"{name}.h5")


def one_line_error(capsys, starts):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"virtual-lab: error: {starts}"), err
    return err


def same_cycles(a, b, n=None):
    """The first ``n`` (default: all) recorded cycles and their truth bit for bit (dtype, shape
    and bytes of every array)."""
    if n is None:
        assert len(a.cycles) == len(b.cycles)
        n = len(a.cycles)
    assert len(a.cycles) >= n and len(b.cycles) >= n
    for i, (x, y) in enumerate(zip(a.cycles[:n], b.cycles[:n])):
        assert (x.repetition, x.label, x.flags) == (y.repetition, y.label, y.flags)
        assert arrays_identical(x.time, y.time) and arrays_identical(x.timing_lines, y.timing_lines)
        assert x.traces.keys() == y.traces.keys()
        assert all(arrays_identical(x.traces[k], y.traces[k]) for k in x.traces), i
        tx, ty = a.truth.cycles[i], b.truth.cycles[i]
        assert all(arrays_identical(getattr(tx, f), getattr(ty, f)) for f in TRUTH_FIELDS), i


# ----------------------------------------------------------------------------- a short run
SHORT = ('seat sigma3="3 psi" air_release=yes\n'
         'confine sigma3="10 psi"\n'
         'warmup cycles=20 deviator="30 psi"\n'
         'permanent model=power a=0.0006 b=0.15\n'
         'load deviator="30 psi" cycles=400 read=1,5,10,20,40,80,160,325,doubling record=from:80 label="repetitive"\n')


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("short")
    path = protocol(tmp, SHORT)
    out = tmp / "short.h5"
    assert run(path, out) == 0
    return path, out, read_record(out)


def test_short_run_reads_back(short_run):
    path, out, rec = short_run
    load = [s for s in load_protocol(path).steps if s.kind == "load"][0]
    assert load.record_set() == [80, 160, 325] and load.read_set() == [1, 5, 10, 20, 40, 80, 160, 325]
    assert rec.stop.exit_status == "success"
    assert [c.repetition for c in rec.cycles] == [80, 160, 325]
    assert all(c.label == "repetitive" for c in rec.cycles)
    assert [r.repetition for r in rec.readings] == load.read_set()
    assert set(rec.channels) == {"load", "deflection"}
    assert sorted(rec.truth.cycles) == [0, 1, 2]
    # each reading is the state after its cycle: dial = H0 (1 - eps1) with eps1 the truth's last sample
    for i, c in enumerate(rec.cycles):
        reading, = [r for r in rec.readings if r.repetition == c.repetition]
        assert reading.dial_height == pytest.approx(H0 * (1 - rec.truth.cycles[i].eps1[-1]), rel=1e-12)
        # the ideal rig applies the deviator asked for (on the initial section A0)
        assert np.max(rec.truth.cycles[i].force) == pytest.approx(30 * PSI * AREA, rel=1e-9)
    # the empirical permanent strain (a N^b, growing) makes the specimen shorter at every reading
    heights = [r.dial_height for r in rec.readings]
    assert all(h1 > h2 for h1, h2 in zip(heights, heights[1:])) and heights[0] < H0


def test_short_run_start_block(short_run):
    path, out, rec = short_run
    st = rec.start
    assert st.source == "synthetic"
    assert st.rig_text == IDEAL.read_text(encoding="utf-8")
    assert st.protocol_text == path.read_text(encoding="utf-8")
    assert st.seed == 7
    assert st.software_versions["virtual_lab"] == virtual_lab.__version__
    assert {"numpy", "scipy", "h5py", "python"} <= set(st.software_versions)
    assert st.fidelity["run"] == "auto"
    assert st.fidelity["scene.unrecorded cycles"] == "specimen only"
    assert st.fidelity["scene.shaken-down cycles"] == "jumped in closed form"
    assert st.fidelity["scene.recorded cycles"] == "whole instrument chain"
    components = {k: v for k, v in st.fidelity.items() if k.startswith("component.")}
    assert components and set(components.values()) == {"ideal"}  # rigs/ideal.toml: every null version
    md = st.metadata
    assert md["protocol"] == "short" and md["rig"] == "ideal"
    assert md["models"]["specimen"] == "particulate"
    assert "0.0006" in md["models"]["permanent strain"] and "0.15" in md["models"]["permanent strain"]
    assert md["models"]["pore pressure"].startswith("none")
    assert md["specimen"]["array"] == "fcc" and md["specimen"]["friction"] == 0.5
    assert md["initial confining pressure [Pa]"] == pytest.approx(3 * PSI, rel=1e-12)
    assert (st.specimen.height, st.specimen.diameter) == pytest.approx((H0, 6 * IN), rel=1e-12)


def test_short_run_report(short_run):
    path, out, rec = short_run
    table = (out.with_name("short-report") / "recorded_cycles.csv").read_text(encoding="utf-8").splitlines()
    header = table[0].split(",")
    assert header[:4] == ["repetition", "label", "sigma3 [psi]", "deviator peak [psi]"]
    rows = [dict(zip(header, r.split(","))) for r in table[1:]]
    assert [int(r["repetition"]) for r in rows] == [80, 160, 325]
    assert all(float(r["sigma3 [psi]"]) == pytest.approx(10.0, rel=1e-12) for r in rows)


def test_same_seed_same_file(tmp_path):
    """On the realistic rig every noise source (microswitch jitter, excitation drift, the
    reader's scatter, the burette reading) draws from the seed: same seed, same bits."""
    path = protocol(tmp_path, 'confine sigma3="10 psi"\n'
                              'load deviator="30 psi" cycles=6 read=1,3,6 record=3,6\n')
    recs = {}
    for name, seed in (("a", 11), ("b", 11), ("c", 12)):
        assert run(path, tmp_path / f"{name}.h5", rig=TTI, seed=seed) == 0
        recs[name] = read_record(tmp_path / f"{name}.h5")
    a, b, c = recs["a"], recs["b"], recs["c"]
    assert [x.repetition for x in a.cycles] == [3, 6]
    same_cycles(a, b)
    assert a.readings == b.readings and a.events == b.events and a.stop == b.stop
    # and the seed matters: another seed changes the noise on the paper
    assert any(not arrays_identical(x.traces[k], y.traces[k]) for x, y in zip(a.cycles, c.cycles) for k in x.traces)


# ----------------------------------------------------------------------------- specimen failure
def test_deviator_beyond_sliding_limit(tmp_path, capsys):
    first = 'confine sigma3="10 psi"\nload deviator="30 psi" cycles=5 read=1,2,doubling record=from:2 label="carried"\n'
    ok_path = protocol(tmp_path, first, "carried")
    # sigma1 / sigma3 = 9 > 2(1 + f)/(1 - f) = 6: the array becomes a mechanism on the first pulse
    bad_path = protocol(tmp_path, first + 'load deviator="80 psi" cycles=5 read=1 record=from:1 label="too much"\n', "fails")
    assert run(ok_path, tmp_path / "ok.h5") == 0
    capsys.readouterr()
    assert run(bad_path, tmp_path / "bad.h5") == 0  # a physical failure is a result, not an error
    printed = capsys.readouterr().out
    assert "(failed: specimen failure" in printed and "event specimen_failure: sigma1 = " in printed
    ok, bad = read_record(tmp_path / "ok.h5"), read_record(tmp_path / "bad.h5")
    assert bad.stop.exit_status == "failed" and "specimen failure" in bad.stop.reason
    fail, = [e for e in bad.events if e.kind == "specimen_failure"]
    assert fail.step == 6 and fail.values["repetition"] == 6
    assert fail.values["sigma3"] == pytest.approx(10 * PSI, rel=1e-12)
    # it fails between the sliding limit (60 psi) and the stress asked for (90 psi)
    assert 60 * PSI * (1 - 1e-9) <= fail.values["sigma1"] <= 90 * PSI
    # everything recorded before the failure is in the file, as a run of the first step alone has it
    assert [c.repetition for c in bad.cycles] == [2, 4]
    same_cycles(bad, ok)
    assert bad.readings == ok.readings and [r.repetition for r in bad.readings] == [1, 2, 4]


# ----------------------------------------------------------------------------- kill and resume
KILLED = ('seat sigma3="3 psi"\n'
          'confine sigma3="10 psi"\n'
          'permanent model=power a=0.0006 b=0.15\n'
          'load deviator="30 psi" on="0.2 s" off="0.3 s" cycles=20 read=1,2,doubling record=last:12 label="kill me"\n')


def cycles_in(path):
    """The cycles a run has published so far, cheaply enough to be asked in a tight loop: from
    the run file's journal (read_journal, no HDF5 read), else the file."""
    from virtual_lab.records.hdf5 import JOURNAL_ATTR
    from virtual_lab.records.journal import journal_path, read_journal

    try:
        import h5py

        with h5py.File(path, "r") as f:
            jid = f.attrs.get(JOURNAL_ATTR)
        found = read_journal(journal_path(path), jid) if jid is not None else None
        if found is not None:
            return sum(len(b.cycles) for b in found.batches)
        return len(read_record(path).cycles)
    except (VirtualLabError, OSError, ValueError):  # not written yet, or being replaced
        return 0


@pytest.fixture(scope="module")
def killed_reference(tmp_path_factory):
    """The kill-me protocol and its uninterrupted run (seed 5)."""
    tmp = tmp_path_factory.mktemp("reference")
    path = protocol(tmp, KILLED, "killed")
    assert run(path, tmp / "reference.h5", seed=5) == 0
    ref = read_record(tmp / "reference.h5")
    assert len(ref.cycles) == 12 and ref.stop.exit_status == "success"
    assert [e.kind for e in ref.events] == ["seated"]
    return path, ref


def test_sigkill_then_resume(killed_reference, tmp_path, capsys):
    path, ref = killed_reference
    out = tmp_path / "killed.h5"
    proc = subprocess.Popen([sys.executable, "-m", "virtual_lab", "run", str(path), "--rig", str(IDEAL),
                             "--out", str(out), "--seed", "5", "--quiet"],
                            cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        # the 12 recorded cycles take about 50 ms: ask without pausing, kill at once
        while cycles_in(out) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.0005)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, f"the run ended before it could be killed ({proc.returncode})"
    killed = read_record(out)
    n = len(killed.cycles)
    assert killed.stop is None and 2 <= n < 12
    # every completed cycle is in the file, bit for bit as the uninterrupted run made it
    same_cycles(killed, ref, n)
    assert killed.readings == ref.readings[:len(killed.readings)]
    assert killed.start == ref.start

    # resuming with another seed is refused and leaves the file alone
    before = out.read_bytes()
    capsys.readouterr()
    assert run(path, out, "--resume", seed=6) == 2
    one_line_error(capsys, "--resume")
    assert out.read_bytes() == before

    assert run(path, out, "--resume", seed=5) == 0
    resumed = read_record(out)
    same_cycles(resumed, ref)
    assert resumed.readings == ref.readings
    assert resumed.events == ref.events
    assert resumed.start == ref.start and resumed.stop == ref.stop
    assert resumed == ref

    # a finished run resumes to itself
    assert run(path, out, "--resume", seed=5) == 0
    assert read_record(out) == ref


def interrupted(path, out, at, look=None, **kw):
    """Run in-process and press Ctrl-C (KeyboardInterrupt) once ``at`` repetitions are done;
    ``look(reps)`` (optional) sees the file on disk as a SIGKILL would leave it."""
    from virtual_lab.protocols.engine import run_protocol
    from virtual_lab.rig.rigfile import load_rig

    def progress(reps, t):
        if look is not None:
            look(reps)
        if reps >= at:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_protocol(load_protocol(path), load_rig(IDEAL), out, seed=5, progress=progress, **kw)
    rec = read_record(out)
    assert rec.stop.exit_status == "aborted" and 0 < len(rec.cycles) < 12
    return rec


def test_resume_after_ctrl_c(killed_reference, tmp_path):
    path, ref = killed_reference
    out = tmp_path / "aborted.h5"
    interrupted(path, out, at=12)
    assert run(path, out, "--resume", seed=5) == 0
    resumed = read_record(out)
    same_cycles(resumed, ref)
    assert resumed.readings == ref.readings and resumed.stop == ref.stop
    assert [e.kind for e in resumed.events] == [e.kind for e in ref.events]


def test_a_recorded_cycle_and_its_reading_are_one_snapshot(killed_reference, tmp_path):
    """On disk during the run (what a SIGKILL would leave), every recorded cycle has its reading."""
    path, ref = killed_reference
    out = tmp_path / "pairs.h5"
    seen = []

    def look(reps):
        rec = read_record(out)
        read_at = {r.repetition for r in rec.readings}
        seen.append(len(rec.cycles))
        assert all(c.repetition in read_at for c in rec.cycles), (reps, [c.repetition for c in rec.cycles])

    interrupted(path, out, at=15, look=look)
    assert max(seen) >= 2


def test_resume_from_a_cycle_published_without_its_reading(killed_reference, tmp_path):
    """A run file whose last cycle was published before its reading (as the writer did when each
    was its own snapshot) resumes to the uninterrupted run: the reading is taken again, once."""
    path, ref = killed_reference
    n = 4
    k = next(i for i, r in enumerate(ref.readings) if r.repetition == ref.cycles[n - 1].repetition)
    truth = Truth(cycles={i: ref.truth.cycles[i] for i in range(n)}, metadata=ref.truth.metadata)
    out = write_record(Record(ref.start, ref.channels, cycles=ref.cycles[:n], readings=ref.readings[:k],
                              events=ref.events, truth=truth), tmp_path / "old.h5")
    assert run(path, out, "--resume", seed=5) == 0
    assert read_record(out) == ref


def test_resume_refuses_another_fidelity(killed_reference, tmp_path, capsys):
    path, ref = killed_reference
    out = tmp_path / "full.h5"
    interrupted(path, out, at=12, fidelity="full")
    capsys.readouterr()
    assert run(path, out, "--resume", seed=5) == 2  # default --fidelity auto


def test_events_on_disk_during_the_run(killed_reference, tmp_path):
    path, ref = killed_reference
    out = tmp_path / "events.h5"
    seen = {}

    def look(reps):
        if reps >= 12 and not seen:
            rec = read_record(out)
            seen.update(cycles=len(rec.cycles), events=[e.kind for e in rec.events])

    interrupted(path, out, at=12, look=look)
    assert seen["cycles"] >= 2
    assert "seated" in seen["events"]


# two finished cheap runs differ in what resume must check (issue 13, item 11: a resume on
# another protocol's finished file exited 0)
CHEAP = 'confine sigma3="10 psi"\nload deviator="10 psi" cycles=2 read=1\n'


@pytest.mark.parametrize("change, named", [
    ("protocol", "protocol text"), ("rig", "rig file text"), ("seed", "seed 7 -> 8"), ("fidelity", "scene fidelity policy")])
def test_resume_refuses_any_difference_even_when_finished(tmp_path, capsys, change, named):
    path = protocol(tmp_path, CHEAP, "cheap")
    out = tmp_path / "cheap.h5"
    assert run(path, out) == 0
    before = out.read_bytes()
    other = protocol(tmp_path, CHEAP.replace("cycles=2", "cycles=3"), "other") if change == "protocol" else path
    extra = ("--fidelity", "full") if change == "fidelity" else ()
    capsys.readouterr()
    assert run(other, out, "--resume", *extra, rig=TTI if change == "rig" else IDEAL, seed=8 if change == "seed" else 7) == 2
    err = one_line_error(capsys, f"--resume = '{out}' is invalid")
    assert named in err
    assert out.read_bytes() == before
    assert run(path, out, "--resume") == 0  # the same protocol, rig, seed and fidelity: already finished
    assert "already finished" in capsys.readouterr().out and out.read_bytes() == before


def test_resume_refuses_other_component_versions(tmp_path):
    """The rig text alone does not fix the components: a study may switch one (RigSpec.with_fidelity)."""
    from virtual_lab.errors import InputError
    from virtual_lab.protocols.engine import run_protocol
    from virtual_lab.rig.rigfile import load_rig

    proto = load_protocol(protocol(tmp_path, CHEAP, "cheap"))
    out = tmp_path / "cheap.h5"
    run_protocol(proto, load_rig(IDEAL), out, seed=7)
    with pytest.raises(InputError) as info:
        run_protocol(proto, load_rig(IDEAL).with_fidelity(reader="full"), out, seed=7, resume=True)
    assert "scene fidelity components" in str(info.value) and "'reader', 'full'" in str(info.value)


# ----------------------------------------------------------------------------- show agrees with run
@pytest.mark.parametrize("name", ["tti_1966_repetitive", "tti_1966_stepdown"])
def test_show_agrees_with_run(name, tmp_path, capsys):
    """``protocol show`` interprets the command stream ``run`` executes: the same simulated
    duration, repetitions, dynamic records and readings (exact: whole cycles of 2.0 s and the
    warm-up's 600 s and 200 s add exactly).  On rigs/ideal.toml the two take about 2 and 1 s;
    the AASHTO files (75 haversine records, about 14 s each) and the factorials (no cycles,
    seconds of specimen curves) are compared with the dispatcher on a stub rig in
    tests/unit/protocols/test_commands.py."""
    from virtual_lab.protocols.engine import run_protocol
    from virtual_lab.rig.rigfile import load_rig

    path = ROOT / "protocols" / f"{name}.protocol"
    assert main(["protocol", "show", str(path), "--format", "json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    summary = run_protocol(load_protocol(path), load_rig(IDEAL), tmp_path / "run.h5", seed=7)
    rec = read_record(tmp_path / "run.h5")
    assert summary.exit_status == "success"
    assert summary.simulated_time == shown["simulated duration [s]"]
    assert summary.repetitions == shown["repetitions"]
    assert summary.recorded == len(rec.cycles) == shown["recordings"]
    assert summary.readings == len(rec.readings) == shown["readings"]


def test_contact_stress_reset(tmp_path):
    rec = ran(tmp_path, 'seat sigma3="10 psi"\n'
                        'sequence sigma3="10 psi" deviator="9 psi" contact="1 psi" cycles=3 record=last\n'
                        'load deviator="9 psi" contact=0 cycles=3 record=last\n', "contact")
    seq, load = rec.truth.cycles[0], rec.truth.cycles[1]
    # ideal cell: the rest deviator is the contact stress on the initial section
    assert np.min(seq.force) == pytest.approx(1 * PSI * AREA, rel=1e-9)
    assert np.max(seq.force) == pytest.approx(10 * PSI * AREA, rel=1e-9)
    assert np.min(load.force) == pytest.approx(0.0, abs=1e-9 * PSI * AREA)


def test_run_file_reduces(short_run):
    """The reduction (which knows records only) reduces a run file with what the file carries:
    the confining pressure per step label, the cell and its static calibration."""
    from virtual_lab.reduction import reduce_file

    path, out, rec = short_run
    red = reduce_file(out)
    cyc = red.cycles
    assert list(cyc["repetition"]) == [80, 160, 325] and cyc["reduced"].all()
    assert np.allclose(cyc["sigma3 [Pa]"], 10 * PSI, rtol=1e-12, atol=0)
    # 30 psi on the initial section; the reduction divides by the current one, V/H from the
    # readings, a few 1e-4 smaller at these strains
    assert np.allclose(cyc["deviator cyclic [Pa]"], 30 * PSI, rtol=1e-3, atol=0)
    assert (cyc["resilient modulus [Pa]"] > 0).all()
    assert (out.with_name("short-report") / "reduction").is_dir()


def test_stepdown_follows_max_time(tmp_path):
    rec = ran(tmp_path, 'confine sigma3="10 psi"\n'
                        'load deviator="10 psi" cycles=100 max_time="20 s" read=1\n'
                        'stepdown from="30 psi" to="25 psi" by="5 psi" deviator="10 psi" cycles=3\n', "maxtime")
    assert [e.kind for e in rec.events].count("max_time") == 1
    assert rec.stop.exit_status == "success"
    assert [c.repetition for c in rec.cycles] == [13, 16]  # 10 cycles in 20 s, then 3 at each level


def test_same_label_two_pressures(tmp_path):
    from virtual_lab.reduction import reduce_file

    rec = ran(tmp_path, 'confine sigma3="10 psi"\n'
                        'load deviator="10 psi" cycles=2 record=last label="repetitive"\n'
                        'confine sigma3="20 psi"\n'
                        'load deviator="10 psi" cycles=2 record=last label="repetitive"\n', "labels")
    assert [t.sigma3[0] / PSI for t in rec.truth.cycles.values()] == pytest.approx([10, 20], rel=1e-12)
    assert list(reduce_file(tmp_path / "labels.h5").cycles["sigma3 [Pa]"] / PSI) == pytest.approx([10, 20], rel=1e-12)


# ----------------------------------------------------------------------------- fidelity
def servo_rig(tmp_path):
    """rigs/tti-1966.toml with its hydraulics at the ideal (servo-ram) fidelity: every other
    instrument realistic, the cell with its piston weight and friction. With the hydraulic ODE
    the recorded pulse itself depends on the specimen's state (the ram is coupled to the load
    path), which blurs the comparison below; the benchmark (tests/benchmarks/bench_protocols.py)
    measures that case on the whole rig."""
    text = TTI.read_text(encoding="utf-8")
    assert re.findall(r"^\[(.+)\]", text, re.M)[-1] == "fidelity", "the [fidelity] table must end the rig file"
    path = tmp_path / "tti-1966-servo.toml"
    path.write_text(text.rstrip("\n") + '\nhydraulics = "ideal"\n', encoding="utf-8")
    return path


FRICTION = 0.45 * LBF  # [N] rigs/tti-1966.toml [cell] friction_force
READER_STEP = 0.01 * IN  # [m] rigs/tti-1966.toml [reader] resolution
BURETTE_STEP = 0.1e-6  # [m^3] rigs/tti-1966.toml [burette] resolution (0.1 cm^3)


def fidelity_pair(tmp_path, sigma3, deviator, cycles):
    path = protocol(tmp_path, f'seat sigma3="3 psi"\nconfine sigma3="{sigma3} psi"\n'
                              f'load deviator="{deviator} psi" on="0.2 s" off="0.3 s" cycles={cycles} '
                              f'read=1,5,10,20,40,80,160 record=from:40\n', "fidelity")
    rig = servo_rig(tmp_path)
    recs = {}
    for fid in ("auto", "full"):
        assert run(path, tmp_path / f"{fid}.h5", "--fidelity", fid, rig=rig, seed=3) == 0
        recs[fid] = read_record(tmp_path / f"{fid}.h5")
    return recs["auto"], recs["full"]


def check_fidelity(auto, full, deviator):
    """What the shortcut may change, and by how much.

    The auto run advances each unrecorded cycle by the specimen alone at the nominal deviator;
    the full run passes every cycle through the cell, whose piston friction F_f adds
    dσ = F_f/A on loading. A peak changed by dσ moves the strains by at most about
    (dσ/σ_d) times the strain range of a cycle; 2x that is allowed for the tangent
    compliance near the peak being larger than the secant one (σ1/σ3 stays well below the
    sliding limit of 6). After a recorded cycle (the same pulse in both runs, with the
    friction) has regained the largest peak, Masing's rule leaves no memory of the smaller
    ones: later recorded cycles agree to rounding.
    Measured (seed 3, σ3 = 10 psi): |Δε1| = 5e-9 on the first recorded cycle (5e-5 of its
    range, the bound is 2e-3), 1e-17 after; traces and forces identical.
    """
    reps = [c.repetition for c in full.cycles]
    assert [c.repetition for c in auto.cycles] == reps and len(reps) >= 2 and reps[0] == 40
    assert full.start.fidelity["run"] == "full" and full.start.fidelity["scene.shaken-down cycles"] == "simulated"
    assert auto.start.fidelity["run"] == "auto"
    dsigma = FRICTION / AREA
    allowed = 2 * dsigma / (deviator * PSI)  # relative change of a strain after a changed peak
    eps_span = max(np.ptp(t.eps1) for t in full.truth.cycles.values())
    for i, (ca, cf) in enumerate(zip(auto.cycles, full.cycles)):
        ta, tf = auto.truth.cycles[i], full.truth.cycles[i]
        rel = allowed if i == 0 else 1e-9
        for f in ("eps1", "eps3", "head_movement"):
            d = np.max(np.abs(getattr(ta, f) - getattr(tf, f)))
            bound = rel * np.ptp(getattr(tf, f))
            assert d <= bound, (ca.repetition, f, d, bound)
        for f in ("force", "sigma3"):  # the recorded pulse itself is the same
            assert np.max(np.abs(getattr(ta, f) - getattr(tf, f))) <= 1e-9 * np.max(np.abs(getattr(tf, f))), (i, f)
        # sigma1 = sigma3 + force / current section V/H: it follows the strains (dA/A <= |de1| + 2|de3|)
        ds1 = np.max(np.abs(ta.sigma1 - tf.sigma1))
        assert ds1 <= 3 * np.max(tf.sigma1 - tf.sigma3) * rel * np.ptp(tf.eps1) + 1e-9 * np.max(tf.sigma1), i
        for k in ca.traces:  # read to 0.01 in: a sub-step difference may flip one reading, no more
            assert np.max(np.abs(ca.traces[k] - cf.traces[k])) <= READER_STEP * (1 + 1e-9), (i, k)
    for ra, rf in zip(auto.readings, full.readings):
        assert ra.repetition == rf.repetition
        assert abs(ra.dial_height - rf.dial_height) <= allowed * eps_span * H0
        assert abs(ra.burette_water - rf.burette_water) <= BURETTE_STEP * (1 + 1e-9)


def test_full_against_auto(tmp_path):
    auto, full = fidelity_pair(tmp_path, sigma3=10, deviator=15, cycles=200)  # records at 40, 80, 160
    check_fidelity(auto, full, deviator=15)


def test_full_against_auto_low_confinement(tmp_path):
    auto, full = fidelity_pair(tmp_path, sigma3=3, deviator=4.5, cycles=81)  # records at 40 and 80
    check_fidelity(auto, full, deviator=4.5)


# ----------------------------------------------------------------------------- protocol show
def test_protocol_show_table(capsys):
    path = ROOT / "protocols" / "tti_1966_repetitive.protocol"
    assert main(["protocol", "show", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"protocol tti_1966_repetitive ({path})"
    assert lines[1].split() == ["line", "step", "duration", "[h]", "readings", "records", "detail"]
    steps = [ln.split() for ln in lines[2:-1]]
    text = path.read_text(encoding="utf-8").splitlines()
    step_lines = [i + 1 for i, t in enumerate(text) if t.strip() and not t.lstrip().startswith("#")]
    assert [int(s[0]) for s in steps] == step_lines
    assert [s[1] for s in steps] == ["specimen", "seat", "confine", "warmup", "permanent", "load"]
    load = steps[-1]
    assert float(load[2]) == pytest.approx(1e6 * 2 / 3600, abs=1e-3) and load[3:5] == ["19", "12"]
    assert lines[-1] == "simulated duration: 23.155 days; 12 dynamic records, 19 height/volume readings"


def test_protocol_show_json(capsys):
    path = ROOT / "protocols" / "aashto_t307_base.protocol"
    assert main(["protocol", "show", str(path), "--format", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["protocol"] == "aashto_t307_base"
    loads = [s for s in doc["steps"] if s["step"] == "load"]
    # a reading follows every recorded cycle: the run file holds 75 readings (show said 0
    # while run took 75, before show read the command stream run executes)
    assert len(loads) == 16 and doc["recordings"] == 75 and doc["readings"] == 75
    # 500 + 15 x 100 haversine cycles of 1.0 s each
    assert doc["simulated duration [s]"] == pytest.approx(2000.0, rel=1e-12)
    assert sum(s["duration [s]"] for s in doc["steps"]) == pytest.approx(doc["simulated duration [s]"], rel=1e-12)
    assert "[sequence 15]" in loads[-1]["detail"] and "36 psi" in loads[-1]["detail"]


# ----------------------------------------------------------------------------- bad input
def test_unknown_protocol_file(tmp_path, capsys):
    assert run(tmp_path / "nope.protocol", tmp_path / "x.h5") == 2
    one_line_error(capsys, "PROTOCOL")
    assert main(["protocol", "show", str(tmp_path / "nope.protocol")]) == 2
    one_line_error(capsys, "PROTOCOL")
    assert not (tmp_path / "x.h5").exists()


def test_malformed_protocol(tmp_path, capsys):
    path = protocol(tmp_path, 'confine sigma3="10 psi"\nload deviator="-5 psi" cycles=3\n', "malformed")
    assert run(path, tmp_path / "x.h5") == 2
    one_line_error(capsys, f"{path}:4: load.deviator")
    assert main(["protocol", "show", str(path), "--format", "json"]) == 2
    one_line_error(capsys, f"{path}:4: load.deviator")
    assert not (tmp_path / "x.h5").exists()


def test_negative_seed(tmp_path, capsys):
    path = protocol(tmp_path, 'load deviator="10 psi" cycles=1\n')
    assert run(path, tmp_path / "x.h5", seed=-1) == 2
    one_line_error(capsys, "--seed")
    assert not (tmp_path / "x.h5").exists()


def test_unknown_rig(tmp_path, capsys):
    path = protocol(tmp_path, 'load deviator="10 psi" cycles=1\n')
    assert run(path, tmp_path / "x.h5", rig=tmp_path / "no-such-rig.toml") == 2
    one_line_error(capsys, "--rig")
    assert not (tmp_path / "x.h5").exists()


def test_existing_run_file_is_not_overwritten(short_run, tmp_path, capsys):
    path, out, rec = short_run
    before = out.read_bytes()
    assert run(path, out) == 2
    one_line_error(capsys, "--out")
    assert out.read_bytes() == before


def test_entry_point_bad_input(tmp_path):
    """The real entry point: exit status 2 and one line on stderr, no traceback."""
    path = protocol(tmp_path, 'load deviator="30 psi" shape=triangle\n', "shape")
    res = subprocess.run([sys.executable, "-m", "virtual_lab", "run", str(path), "--out", str(tmp_path / "x.h5"),
                          "--quiet"], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and res.stderr.startswith(f"virtual-lab: error: {path}:3: load.shape"), res.stderr


def test_run_file_carries_the_operator_sheet(short_run):
    """The start block holds the rig's operator data sheet (records.OperatorSheet): σ3 by cycle
    label as the protocol sets it, the ideal cell's corrections (none), the soil of report 99-1
    Ch. IV (Gs 2.653, w 6.8 %)."""
    from virtual_lab.protocols.program import confining_by_label
    from virtual_lab.records import operator_sheet

    path, out, rec = short_run
    sheet = operator_sheet(rec)
    assert sheet.confining == confining_by_label(load_protocol(path)) == {"repetitive": pytest.approx(10 * PSI, rel=1e-12)}
    assert sheet.cell.piston_area == 0.0 and sheet.specific_gravity == 2.653 and sheet.water_content == 0.068
    assert sheet.dry_mass == pytest.approx(rec.start.specimen.dry_mass, rel=1e-12)
