"""Output files of every command that writes (issue 13 items 7, 15, 17, 18; docs/reliability.md
"Output files"):

* a bad output path (a directory where a file is wanted, a file where a folder is wanted or in
  the way of one, a path under /proc) is refused before any work, with one line naming the option
  and exit status 2, and nothing is written (``run`` leaves no run file when its report folder
  cannot be made; ``study`` refuses before it runs);
* one policy: an existing output is refused without ``--overwrite``; with it, the old file is
  replaced only when the new one is complete (``run --overwrite`` interrupted leaves the old file
  and a resumable ``<stem>.partial.h5``);
* a run file being written is locked: a second writer is refused naming the file and the PID
  holding it; the stale lock of a SIGKILLed run does not block ``--resume``;
* files written through temporary files get the usual permissions (0666 less the umask).

Cost: a 1-cycle record and a short run on rigs/ideal.toml (well under a second of CPU each), one
subprocess run killed with SIGKILL, a few reports of the 1-cycle record.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from virtual_lab.cli import main
from virtual_lab.errors import VirtualLabError
from virtual_lab.fileio import lock_path, partial_path
from virtual_lab.records import read_record

ROOT = Path(__file__).resolve().parents[2]
IDEAL = ROOT / "rigs" / "ideal.toml"
SPECIMEN = ["--array", "fcc", "--formulation", "consistent", "--modulus", "10e6", "--poisson", "0.2",
            "--friction", "0.5"]
PACKING = ["--lattice", "loose-3d", "--cells", "2", "--modulus", "10e6", "--poisson", "0.2", "--friction", "0.2",
           "--sigma3", "30"]
PROTOCOL = ('specimen array=fcc formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5 radius="0.1 in"\n'
            'seat sigma3="3 psi"\n'
            'confine sigma3="10 psi"\n'
            'load deviator="30 psi" on="0.2 s" off="0.3 s" cycles={cycles} read=1,doubling record=last:{records} '
            'label="outputs"\n')


def record_argv(out, *extra):
    return ["record", "--rig", str(IDEAL), *SPECIMEN, "--sigma3", "20", "--deviator", "10", "--cycles", "1",
            "--seed", "5", "--out", str(out), *extra]


def write_protocol(folder, cycles=6, records=3):
    path = folder / "outputs.protocol"
    path.write_text(PROTOCOL.format(cycles=cycles, records=records), encoding="utf-8")
    return path


def run_argv(protocol, out, *extra, seed=5):
    return ["run", str(protocol), "--rig", str(IDEAL), "--out", str(out), "--seed", str(seed), "--quiet", *extra]


def one_line_error(capsys, option):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"virtual-lab: error: {option} = "), err
    return err


def tree(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("outputs") / "rec.h5"
    assert main(record_argv(out)) == 0
    return out


@pytest.fixture(scope="module")
def protocol_file(tmp_path_factory):
    return write_protocol(tmp_path_factory.mktemp("protocol"))


# ----------------------------------------------------------------------------- item 7: bad paths
def bad_file_paths(tmp):
    """(kind, path) of output files that cannot be written."""
    (tmp / "afile").write_text("in the way\n")
    (tmp / "adir").mkdir()
    return [("a directory", tmp / "adir"), ("under a file", tmp / "afile" / "x.h5"),
            ("under /proc", Path("/proc/virtual-lab-test.h5")), ("deep under /proc", Path("/proc/vl/x/y.h5"))]


def bad_folder_paths(tmp):
    """(kind, path) of output folders that cannot be made."""
    (tmp / "afile").write_text("in the way\n")
    return [("a file", tmp / "afile"), ("under a file", tmp / "afile" / "sub"),
            ("under /proc", Path("/proc/virtual-lab-test")), ("under /sys", Path("/sys/virtual-lab-test/x"))]


FILE_COMMANDS = {  # command -> argv for an output file `out` (with the option that names it)
    "record": lambda out, ctx: record_argv(out),
    "run --out": lambda out, ctx: run_argv(ctx["protocol"], out),
    "packing make": lambda out, ctx: ["packing", "make", *PACKING, "--out", str(out)],
}
FOLDER_COMMANDS = {  # command -> (argv for an output folder `out`, option)
    "run --report": (lambda out, ctx: run_argv(ctx["protocol"], ctx["tmp"] / "ok.h5", "--report", str(out)),
                     "--report"),
    "plot": (lambda out, ctx: ["plot", str(ctx["record"]), "--cycle", "1", "--out", str(out)], "--out"),
    "reduce --out": (lambda out, ctx: ["reduce", str(ctx["record"]), "--out", str(out)], "--out"),
    "report": (lambda out, ctx: ["report", str(ctx["record"]), "--out", str(out)], "--out"),
    "demo": (lambda out, ctx: ["demo", "--out", str(out)], "--out"),
    "study": (lambda out, ctx: ["study", "factorial", "--out", str(out), "--quiet"], "--out"),
}


@pytest.fixture
def no_work(monkeypatch):
    """The expensive parts fail the test if reached: the checks must come first."""
    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the output path was checked")

    import virtual_lab.cli.demo as demo
    import virtual_lab.protocols.engine as engine
    import virtual_lab.studies.factorial as factorial

    monkeypatch.setattr(factorial, "run", forbidden)
    monkeypatch.setattr(demo, "compute", forbidden)
    monkeypatch.setattr(engine, "compile_protocol", forbidden)


@pytest.mark.parametrize("command", FILE_COMMANDS)
def test_bad_output_file_is_refused_before_any_work(command, recorded, protocol_file, tmp_path, capsys, no_work):
    ctx = {"record": recorded, "protocol": protocol_file, "tmp": tmp_path}
    for kind, out in bad_file_paths(tmp_path):
        before = tree(tmp_path)
        assert main(FILE_COMMANDS[command](out, ctx)) == 2, kind
        one_line_error(capsys, "--out")
        assert tree(tmp_path) == before, kind


@pytest.mark.parametrize("command", FOLDER_COMMANDS)
def test_bad_output_folder_is_refused_before_any_work(command, recorded, protocol_file, tmp_path, capsys, no_work):
    ctx = {"record": recorded, "protocol": protocol_file, "tmp": tmp_path}
    argv, option = FOLDER_COMMANDS[command]
    for kind, out in bad_folder_paths(tmp_path):
        before = tree(tmp_path)
        assert main(argv(out, ctx)) == 2, kind
        one_line_error(capsys, option)
        assert tree(tmp_path) == before, kind  # run: no run file left behind


def test_bad_output_paths_in_a_subprocess(tmp_path):
    """The entry point as a user meets it: no traceback, exit 2, one line."""
    proc = subprocess.run([sys.executable, "-m", "virtual_lab", *record_argv(tmp_path)], capture_output=True,
                          text=True, cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "is a directory" in proc.stderr


# ----------------------------------------------------------------------------- item 17: one policy
def test_every_command_refuses_an_existing_output_without_overwrite(recorded, tmp_path, capsys):
    """Write once, then again: refused (one line naming --overwrite, the old output byte for byte
    as it was), then replaced with --overwrite."""
    rec = tmp_path / "rec.h5"
    rec.write_bytes(recorded.read_bytes())
    cases = [  # (argv, the output file to compare)
        (record_argv(tmp_path / "again.h5"), tmp_path / "again.h5"),
        (["plot", str(rec), "--cycle", "1", "--out", str(tmp_path / "plots")], tmp_path / "plots" / "cycle-001.png"),
        (["reduce", str(rec), "--out", str(tmp_path / "reduced")], tmp_path / "reduced" / "index.html"),
        (["report", str(rec)], tmp_path / "rec-report" / "index.html"),
        (["packing", "make", *PACKING, "--out", str(tmp_path / "p.npz")], tmp_path / "p.npz"),
    ]
    for argv, output in cases:
        assert main(argv) == 0, argv
        first = output.read_bytes()
        capsys.readouterr()
        assert main(argv) == 2, argv
        err = one_line_error(capsys, "--out")
        assert "--overwrite" in err
        assert output.read_bytes() == first
        assert main([*argv, "--overwrite"]) == 0, argv
        assert output.is_file() and not partial_path(output).exists()


def test_demo_and_study_refuse_existing_outputs(tmp_path, capsys, no_work):
    (tmp_path / "demo").mkdir()
    (tmp_path / "demo" / "curves.csv").write_text("old\n")
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 2
    assert "--overwrite" in one_line_error(capsys, "--out")
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "summary.md").write_text("old\n")
    assert main(["study", "factorial", "--out", str(tmp_path / "study"), "--quiet"]) == 2
    assert "--overwrite" in one_line_error(capsys, "--out")
    assert (tmp_path / "demo" / "curves.csv").read_text() == "old\n"
    assert (tmp_path / "study" / "summary.md").read_text() == "old\n"


def test_run_refuses_an_existing_report_without_overwrite(protocol_file, tmp_path, capsys):
    out = tmp_path / "r.h5"
    (tmp_path / "r-report").mkdir()
    (tmp_path / "r-report" / "index.html").write_text("an earlier report\n")
    assert main(run_argv(protocol_file, out)) == 2
    one_line_error(capsys, "--report")
    assert not out.exists()


def test_run_overwrite_keeps_the_old_file_until_the_new_run_is_complete(protocol_file, tmp_path, capsys):
    from virtual_lab.protocols.engine import run_protocol
    from virtual_lab.protocols.parser import load_protocol
    from virtual_lab.rig.rigfile import load_rig

    out = tmp_path / "o.h5"
    assert main(run_argv(protocol_file, out, seed=5)) == 0
    old = out.read_bytes()

    def interrupt(reps, t):
        if reps >= 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_protocol(load_protocol(protocol_file), load_rig(IDEAL), out, seed=6, overwrite=True, progress=interrupt)
    assert out.read_bytes() == old  # the old run is whole and unchanged
    partial = read_record(partial_path(out))  # the new one so far: every completed cycle, readable
    assert partial.start.seed == 6 and partial.stop.exit_status == "aborted" and len(partial.cycles) >= 1
    assert not lock_path(out).exists()

    # --resume continues the unfinished replacement and puts it in place when it finishes
    assert main(run_argv(protocol_file, out, "--resume", seed=6)) == 0
    assert not partial_path(out).exists()
    fresh = tmp_path / "fresh.h5"
    assert main(run_argv(protocol_file, fresh, seed=6)) == 0
    assert read_record(out) == read_record(fresh)

    # --overwrite to the end: replaced by the complete new run
    assert main(run_argv(protocol_file, out, "--overwrite", seed=5)) == 0
    new = read_record(out)
    assert new.start.seed == 5 and new.stop.exit_status == "success" and not partial_path(out).exists()


def test_record_overwrite_interrupted_keeps_the_old_record(recorded, tmp_path, monkeypatch, capsys):
    import virtual_lab.cli.rig as rig_cli

    out = tmp_path / "r.h5"
    out.write_bytes(recorded.read_bytes())
    real = rig_cli.record_run

    def interrupted(*args, on_cycle=None, **kwargs):
        def stop(res):
            on_cycle(res)
            raise KeyboardInterrupt
        return real(*args, on_cycle=stop, **kwargs)

    monkeypatch.setattr(rig_cli, "record_run", interrupted)
    assert main(record_argv(out, "--overwrite")) == 130
    assert out.read_bytes() == recorded.read_bytes()
    assert read_record(partial_path(out)).stop.exit_status == "aborted"
    assert "is unchanged" in capsys.readouterr().err


def test_missing_output_folders_are_made(tmp_path, capsys):
    assert main(record_argv(tmp_path / "new" / "deeper" / "r.h5")) == 0
    assert main(["packing", "make", *PACKING, "--out", str(tmp_path / "new" / "p" / "p.npz")]) == 0
    assert read_record(tmp_path / "new" / "deeper" / "r.h5").stop.exit_status == "success"
    assert (tmp_path / "new" / "p" / "p.npz").is_file()


# ----------------------------------------------------------------------------- item 15: the lock
def cycles_in(path):
    try:
        return len(read_record(path).cycles)
    except (VirtualLabError, OSError):  # not written yet
        return 0


#: a real run (``run_protocol``, as ``virtual-lab run`` calls it) that stops in the middle: once
#: its first recorded cycle is in the file it waits, holding the lock, until it is killed; so the
#: test needs no long protocol to catch the run before it ends, and the resume has little left
HELD_RUN = """
import sys, time
from virtual_lab.protocols.engine import run_protocol
from virtual_lab.protocols.parser import load_protocol
from virtual_lab.rig.rigfile import load_rig


def hold(repetitions, simulated_time):
    while repetitions >= int(sys.argv[4]):
        time.sleep(60)


run_protocol(load_protocol(sys.argv[1]), load_rig(sys.argv[2]), sys.argv[3], seed=5, progress=hold)
"""


def test_a_run_file_being_written_is_locked_and_a_stale_lock_does_not_block(tmp_path, capsys):
    protocol = write_protocol(tmp_path, cycles=6, records=3)  # cycles 4-6 recorded
    out = tmp_path / "locked.h5"
    proc = subprocess.Popen([sys.executable, "-c", HELD_RUN, str(protocol), str(IDEAL), str(out), "4"], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while cycles_in(out) < 1 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None, "the run ended before the test could see it running"
        before = out.read_bytes()
        for extra in (["--overwrite"], ["--resume"]):
            assert main(run_argv(protocol, out, *extra)) == 2
            err = one_line_error(capsys, "--out")
            assert str(out) in err and f"PID {proc.pid}" in err, err
        assert proc.poll() is None, "the run ended before the test could kill it"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert len(read_record(out).cycles) >= len(read_record_bytes(before, tmp_path).cycles)
    assert lock_path(out).exists()  # left by the killed run: stale, it must not block
    assert main(run_argv(protocol, out, "--resume")) == 0
    assert read_record(out).stop.exit_status == "success"
    assert not lock_path(out).exists()


def read_record_bytes(data, folder):
    path = folder / "snapshot.h5"
    path.write_bytes(data)
    return read_record(path)


# ----------------------------------------------------------------------------- item 18: umask
@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield 0o640
    os.umask(old)


def test_written_files_get_the_usual_permissions(recorded, tmp_path, umask_027):
    mode = umask_027
    rec = tmp_path / "rec.h5"
    assert main(record_argv(rec)) == 0
    assert main(["reduce", str(rec), "--out", str(tmp_path / "reduced")]) == 0
    assert main(["plot", str(rec), "--cycle", "1", "--out", str(tmp_path / "plots")]) == 0
    assert main(["packing", "make", *PACKING, "--out", str(tmp_path / "p.npz")]) == 0
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) > 10 and {p.name for p in files} >= {"rec.h5", "index.html", "cycle-001.png", "p.npz",
                                                           "cycles.csv"}
    wrong = {str(p.relative_to(tmp_path)): oct(p.stat().st_mode & 0o777) for p in files
             if p.stat().st_mode & 0o777 != mode}
    assert not wrong, wrong


def test_study_files_get_the_usual_permissions(tmp_path, umask_027):
    from virtual_lab.studies.output import StudyOutput

    with StudyOutput(tmp_path / "study") as out:
        out.write_text("summary.md", "text\n")
        out.write_timings("serial", ["* nothing timed"])
    modes = {p.name: p.stat().st_mode & 0o777 for p in (tmp_path / "study").iterdir()}
    assert modes == {"summary.md": umask_027, "timings.md": umask_027}
