"""The run command's report written by a child forked when the command starts
(virtual_lab/cli/_report_worker.py): the same report as in process, and every failure of the
child leaves the report to the command."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from virtual_lab.cli import _report_worker
from virtual_lab.errors import InputError

ROOT = Path(__file__).resolve().parents[1].parent
STEPS = ['specimen array=fcc formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5',
         'seat sigma3="3 psi" air_release=yes', 'confine sigma3="30 psi"',
         'load deviator="20 psi" on="0.2 s" off="1.8 s" cycles=5 read=1,5 record=1,5']

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the worker is forked on Linux only")


def _run(folder: Path, worker: str) -> tuple[str, dict[str, bytes]]:
    folder.mkdir()
    (folder / "short.protocol").write_text("".join(s + "\n" for s in STEPS))
    env = dict(os.environ, VIRTUAL_LAB_REPORT_WORKER=worker, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-m", "virtual_lab", "run", "short.protocol", "--out", "short.h5",
                           "--seed", "3", "--quiet"], cwd=folder, env=env, capture_output=True, text=True,
                          check=True)
    report = folder / "short-report"
    files = {str(p.relative_to(report)): p.read_bytes() for p in sorted(report.rglob("*")) if p.is_file()}
    return done.stdout, files


def _normalised(data: bytes) -> bytes:
    # the report names its folder and the time the run file was written (to the minute)
    return re.sub(rb"\d{4}-\d\d-\d\d \d\d:\d\d UTC", b"TIME", data.replace(b"/auto/", b"/X/").replace(b"/off/", b"/X/"))


def _same_reports(a: Path, b: Path) -> None:
    """Every file of report folder ``b`` is in ``a`` with the same bytes (folder names and file
    dates aside)."""
    for f in sorted(b.rglob("*")):
        if f.is_file():
            rel = f.relative_to(b)
            assert _normalised((a / rel).read_bytes()).replace(a.name.encode(), b"X") == \
                _normalised(f.read_bytes()).replace(b.name.encode(), b"X"), rel


def test_worker_writes_the_report_the_command_writes(tmp_path):
    out_off, files_off = _run(tmp_path / "off", "off")
    out_auto, files_auto = _run(tmp_path / "auto", "auto")
    assert out_auto.replace("/auto/", "/X/") == out_off.replace("/off/", "/X/")
    assert sorted(files_auto) == sorted(files_off) and "index.html" in files_auto
    for name in files_off:
        assert _normalised(files_auto[name]) == _normalised(files_off[name]), name


def _in_child(code: str) -> str:
    env = dict(os.environ, VIRTUAL_LAB_REPORT_WORKER="auto", PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True, text=True,
                          check=True).stdout


def test_a_failing_worker_gives_none_and_no_child_is_left(tmp_path):
    out = _in_child(f"""
        import os
        from virtual_lab.cli._report_worker import ReportWorker
        w = ReportWorker.start()
        print(w is not None)
        print(w.write({str(tmp_path / 'missing.h5')!r}, None, "us"))   # the child's report fails
        print(w.write({str(tmp_path / 'missing.h5')!r}, None, "us"))   # used up
        try:
            os.waitpid(w.pid, 0)
            print("child left")
        except ChildProcessError:
            print("reaped")
        w2 = ReportWorker.start()
        w2.cancel()                                                     # the run failed: no report
        w2.cancel()
        try:
            os.waitpid(w2.pid, 0)
            print("child left")
        except ChildProcessError:
            print("reaped")
    """)
    assert out.split() == ["True", "None", "None", "reaped", "reaped"]


def test_no_worker_with_other_threads_or_when_off(monkeypatch):
    monkeypatch.setenv(_report_worker.WORKER_VARIABLE, "off")
    assert _report_worker.ReportWorker.start() is None
    monkeypatch.setenv(_report_worker.WORKER_VARIABLE, "sometimes")
    with pytest.raises(InputError, match="VIRTUAL_LAB_REPORT_WORKER"):
        _report_worker.ReportWorker.start()
    out = _in_child("""
        import threading, time
        from virtual_lab.cli._report_worker import ReportWorker
        t = threading.Thread(target=time.sleep, args=(1,)); t.start()
        print(ReportWorker.start())   # forking with another thread running is not safe: none
    """)
    assert out.strip() == "None"


def test_with_the_worker_the_command_itself_never_imports_pandas(tmp_path):
    (tmp_path / "short.protocol").write_text("".join(s + "\n" for s in STEPS))
    out = _in_child(f"""
        import contextlib, io, os, sys
        os.chdir({str(tmp_path)!r})
        from virtual_lab.cli import main
        with contextlib.redirect_stdout(io.StringIO()) as text:
            code = main(["run", "short.protocol", "--out", "short.h5", "--quiet"])
        print(code, "pandas" in sys.modules, os.path.exists("short-report/index.html"), "report:" in text.getvalue())
    """)
    assert out.split() == ["0", "False", "True", "True"]


def test_the_worker_reads_the_snapshots_it_is_told_of(tmp_path):
    """The run tells the worker of each snapshot (the writer's on_publish): at the end it reads
    only what is new, and the report is the one written from the closed file in process."""
    out = _in_child(f"""
        import os, re, sys
        sys.path.insert(0, {str(ROOT / 'tests' / 'unit' / 'records')!r})
        from records_builders import make_record
        from virtual_lab.cli._report_worker import ReportWorker
        from virtual_lab.records import RecordWriter
        from virtual_lab.report import write_report
        rec = make_record(6, seed=4)
        w = ReportWorker.start()
        path = {str(tmp_path / 'grow.h5')!r}
        writer = RecordWriter(path, rec.start, rec.channels, truth_metadata=rec.truth.metadata, fsync=False,
                              on_publish=w.published)
        for i, c in enumerate(rec.cycles):
            writer.append(c, rec.truth.cycles.get(i))
        for r in rec.readings:
            writer.add_reading(r)
        writer.add_events(rec.events)
        import time; time.sleep(1.0)   # the worker reads the snapshots meanwhile
        writer.close("success")
        got = w.write(path, {str(tmp_path / 'by-worker')!r}, "us")
        print(got.cycles_from_snapshots)
        ref = write_report(path, {str(tmp_path / 'in-process')!r}, units="us")
        print(sorted(p.name for p in got.files) == sorted(p.name for p in ref.files))
        print(got.summary == ref.summary_text())
    """)
    lines = out.split()
    assert int(lines[0]) >= 1 and lines[1:] == ["True", "True"]
    _same_reports(tmp_path / "by-worker", tmp_path / "in-process")


@pytest.mark.parametrize("changed", [False, True])
def test_the_report_made_at_the_close_is_the_closed_files(tmp_path, changed):
    """In journal mode the close is published (stop block in the journal) before the last
    snapshot: the worker makes the report then, and writes it only if the closed file holds the
    same record; a file that changed meanwhile (here: rewritten with another stop reason) gets
    the report of what it holds."""
    out = _in_child(f"""
        import os, re, sys, time
        sys.path.insert(0, {str(ROOT / 'tests' / 'unit' / 'records')!r})
        from records_builders import make_record
        from virtual_lab.cli._report_worker import ReportWorker
        from virtual_lab.records import Record, RecordWriter, Stop, read_record, write_record
        from virtual_lab.report import write_report
        rec = make_record(6, seed=4)
        w = ReportWorker.start()
        path = {str(tmp_path / 'grow.h5')!r}
        w.plan(path, {str(tmp_path / 'by-worker')!r}, "us")
        writer = RecordWriter(path, rec.start, rec.channels, truth_metadata=rec.truth.metadata, fsync=False,
                              on_publish=w.published, journal=True)
        for i, c in enumerate(rec.cycles):
            writer.append(c, rec.truth.cycles.get(i))
        for r in rec.readings:
            writer.add_reading(r)
        writer.add_events(rec.events)
        writer.close("success", "as planned")
        time.sleep(1.5)   # the worker makes the report meanwhile
        if {changed!r}:
            back = read_record(path)
            write_record(Record(back.start, back.channels, back.cycles, back.readings, back.events,
                                Stop("failed", "changed after the close"), back.truth), path)
        got = w.write(path, {str(tmp_path / 'by-worker')!r}, "us")
        print(got.made_at_close)
        ref = write_report(path, {str(tmp_path / 'in-process')!r}, units="us")
        print(sorted(p.name for p in got.files) == sorted(p.name for p in ref.files))
    """)
    assert out.split() == [str(not changed), "True"]
    _same_reports(tmp_path / "by-worker", tmp_path / "in-process")
    assert (b"changed after the close" in (tmp_path / "by-worker" / "index.html").read_bytes()) == changed


@pytest.mark.parametrize("protocol", ["short", "aashto_t307_base"])
def test_after_preload_a_report_imports_nothing(tmp_path, protocol):
    """What the worker imports while the run goes on (report.writer.preload) is all a report of a
    run imports: the report after the run pays no import (the main job's report in a fresh worker
    was 0.29 s, 0.14 s once preloaded).  A module imported lazily by new report code and missing
    from preload fails here."""
    if protocol == "short":
        (tmp_path / "short.protocol").write_text("".join(s + "\n" for s in STEPS))
        source = tmp_path / "short.protocol"
    else:
        source = ROOT / "protocols" / f"{protocol}.protocol"
    env = dict(os.environ, VIRTUAL_LAB_REPORT_WORKER="off", PYTHONPATH=str(ROOT))
    subprocess.run([sys.executable, "-m", "virtual_lab", "run", str(source), "--out", str(tmp_path / "run.h5"),
                    "--quiet"], env=env, capture_output=True, check=True)
    out = _in_child(f"""
        import sys
        from virtual_lab.report import write_report
        from virtual_lab.report.writer import preload
        preload()
        before = set(sys.modules)
        write_report({str(tmp_path / 'run.h5')!r}, {str(tmp_path / 'report')!r}, units="us")
        print(sorted(set(sys.modules) - before))
    """)
    assert out.strip() == "[]"
