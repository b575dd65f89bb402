"""The run command's report written by a process started with the run (issue 11, item 1).

``virtual-lab run`` writes the report after the run has closed the run file (the report is made
from the file alone).  Its modules — pandas above all, about 0.3 s of CPU to import, then the
reduction's and the report's — are not needed before that moment, so a child forked when the
command starts imports them on the machine's other core while the run goes on, then waits; when
the run has finished, it is handed the run file and writes the report exactly as
:func:`virtual_lab.report.write_report` does in process (the same function, the same bytes), and
sends back what the command prints.  While it waits it reads each snapshot of the growing run
file that the run tells it of (:meth:`ReportWorker.published`, the writer's ``on_publish``): only
the cycles new in it, into a :class:`~virtual_lab.records.hdf5.RecordCache`, so that at the end
only the last cycles, the tables and the stop block are read (a writer only appends, so the
record is the one ``read_record`` reads from the closed file; the AASHTO T 307 run's 75 cycles
were 0.2 s of reading after the run).  The work is the same; the user waits less for it on a
machine with more than one core (the main job: about 0.3 s of 1.0).  The run writes its file in
journal mode, so a hint costs the worker the journal's new entries only (the file is opened
again only when a snapshot replaced it); and when no hint waits, the worker reduces the cycles
it has (:func:`virtual_lab.reduction.pipeline.prime` into a
:class:`~virtual_lab.reduction.pipeline.ReductionMemo`, stopped as soon as a message arrives),
so that the report after the run reduces again only the cycles whose inputs changed: the same
report, bit for bit (a memo keeps a cycle's result only with every input it was made from).

The child is only a helper: if it cannot be started (not Linux — macOS's system frameworks are not
safe to fork — other threads running in this process, ``VIRTUAL_LAB_REPORT_WORKER=off``) or fails in any way, :meth:`ReportWorker.write`
returns None and the command writes the report itself, raising what the report raises.  The child
ignores Ctrl-C (the run's process handles it and tells the child to stop by closing its pipe), and
exits when its pipe closes, so it never outlives the command.  Nothing of it is visible in the
report: ``tests/unit/test_report_worker.py`` compares the two ways byte for byte.
"""

from __future__ import annotations

import json
import os
import select
import signal
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError

WORKER_VARIABLE = "VIRTUAL_LAB_REPORT_WORKER"
WORKER_MODES = ("auto", "off")


def mode() -> str:
    value = os.environ.get(WORKER_VARIABLE, "auto").strip().lower() or "auto"
    if value not in WORKER_MODES:
        raise InputError(WORKER_VARIABLE, os.environ.get(WORKER_VARIABLE), "one of " + ", ".join(WORKER_MODES))
    return value


@dataclass
class WrittenReport:
    """What the command prints of a report the worker wrote (the attributes of
    :class:`virtual_lab.report.writer.Report` it uses)."""

    index: Path
    files: list[Path] = field(default_factory=list)
    summary: str = ""
    #: cycles the worker had read from the run's snapshots before the job (not read again)
    cycles_from_snapshots: int = 0
    #: the report was made when the run's close was published (the closed file held its record)
    made_at_close: bool = False

    def summary_text(self) -> str:
        return self.summary


def _lines(fd: int):
    """The newline-terminated messages arriving on ``fd``, one batch per read (a list of
    bytes), until the pipe closes (a last, unterminated piece is kept in the final batch)."""
    pending = b""
    while True:
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            if pending:
                yield [pending]
            return
        pending += chunk
        *done, pending = pending.split(b"\n")
        if done:
            yield done


def _waiting(fd: int) -> bool:
    """Whether more messages wait on ``fd`` (then the worker reads them before anything else)."""
    try:
        return bool(select.select([fd], [], [], 0)[0])
    except (OSError, ValueError):
        return False


def _read_all(fd: int) -> bytes:
    chunks = []
    while True:
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


class ReportWorker:
    """A forked child holding the report's modules, waiting for a run file (see the module)."""

    def __init__(self, pid: int, to_child: int, from_child: int):
        self.pid, self._to_child, self._from_child = pid, to_child, from_child
        self._done = False

    @classmethod
    def start(cls) -> "ReportWorker | None":
        """Fork the worker; None when it cannot or should not be (see the module's docstring)."""
        if (mode() == "off" or not hasattr(os, "fork") or not sys.platform.startswith("linux")
                or threading.active_count() > 1):
            return None
        sys.stdout.flush()  # what the parent has buffered must not be written twice
        sys.stderr.flush()
        job_r, job_w = os.pipe()
        res_r, res_w = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            for fd in (job_r, job_w, res_r, res_w):
                os.close(fd)
            return None
        if pid == 0:  # the child: never returns
            os.close(job_w)
            os.close(res_r)
            _child(job_r, res_w)
        os.close(job_r)
        os.close(res_w)
        os.set_blocking(job_w, False)  # snapshot hints never block the run (see published)
        return cls(pid, job_w, res_r)

    def published(self, path, n_cycles: int) -> None:
        """Tell the worker that a snapshot of the run file is at ``path`` (the writer's
        ``on_publish``): it reads its new cycles while the run goes on.  A hint only: never
        blocks the run (a full pipe drops it; the next one, or the job, carries on) and never raises."""
        if self._done or n_cycles == 0:
            return
        try:
            os.write(self._to_child, json.dumps({"snapshot": os.fspath(path)}).encode() + b"\n")
        except (OSError, ValueError):  # full (non-blocking pipe), or the worker gone
            pass

    def plan(self, source, out_dir, units: str) -> None:
        """Tell the worker, before the run, which report the job will ask for: it makes it as
        soon as the run's close is published (the stop block in the journal), while the run
        writes its last snapshot, and writes it only when the job confirms (:meth:`write`)."""
        if self._done:
            return
        message = {"plan": {"source": os.fspath(source), "out_dir": None if out_dir is None else os.fspath(out_dir),
                            "units": units}}
        try:
            os.write(self._to_child, json.dumps(message).encode() + b"\n")
        except (OSError, ValueError):  # a hint: the job carries everything again
            pass

    def write(self, source, out_dir, units: str) -> WrittenReport | None:
        """The report of ``source`` written into ``out_dir`` by the worker; None if it failed
        (the caller then writes it in process)."""
        if self._done:
            return None
        job = json.dumps({"job": {"source": os.fspath(source), "out_dir": None if out_dir is None else os.fspath(out_dir),
                                  "units": units}}).encode() + b"\n"
        try:
            os.set_blocking(self._to_child, True)
            _write_all(self._to_child, job)
            os.close(self._to_child)
            answer = _read_all(self._from_child)
        except OSError:
            answer = b""
        finally:
            self._finish()
        try:
            result = json.loads(answer.decode())
        except (UnicodeDecodeError, ValueError):
            return None
        if not isinstance(result, dict) or "index" not in result:
            return None
        return WrittenReport(Path(result["index"]), [Path(f) for f in result["files"]], result["summary"],
                             int(result.get("cycles_from_snapshots", 0)), bool(result.get("made_at_close", False)))

    def cancel(self) -> None:
        """Stop the worker without a report (the run failed or was interrupted)."""
        if not self._done:
            for fd in (self._to_child,):
                try:
                    os.close(fd)
                except OSError:
                    pass
            self._finish()

    def _finish(self) -> None:
        self._done = True
        try:
            os.close(self._from_child)
        except OSError:
            pass
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass


def _child(job_fd: int, result_fd: int) -> None:
    status = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        from ..report import write_report  # the report's modules: pandas, the reduction, the page (the point)
        from ..report.content import run_date
        from ..report.writer import build_report, preload

        preload()  # and what write_report imports when it first runs

        from ..records.hdf5 import RecordCache, read_record
        from ..reduction.pipeline import ReductionMemo, prime

        cache, memo, request = RecordCache(), ReductionMemo(), None
        plan, early = None, None  # the report asked for; the one made when the close was published
        for batch in _lines(job_fd):
            messages = [json.loads(line.decode()) for line in batch if line.strip()]
            request = next((m["job"] for m in messages if "job" in m), None)
            if request is not None:
                break
            plan = next((m["plan"] for m in messages if "plan" in m), plan)
            snapshots = [m["snapshot"] for m in messages if "snapshot" in m]
            if snapshots:  # only the latest of a batch: the ones before it are in it
                try:
                    growing = read_record(snapshots[-1], cache=cache)
                except Exception:  # noqa: BLE001 - a hint (the file may have been renamed since): the
                    growing = None  # job reads the file itself; the cache checks what it holds at each use
                if growing is not None and growing.stop is not None and plan is not None and early is None:
                    # the close is published: the report, made now, while the run writes the last snapshot
                    try:
                        early = (growing, run_date(plan["source"]), plan,
                                 build_report(plan["source"], plan["out_dir"], units=plan["units"], record=growing,
                                              memo=memo))
                    except Exception:  # noqa: BLE001 - an aid: the job makes the report again
                        early = None
                elif growing is not None and not _waiting(job_fd):  # idle: reduce the new cycles now
                    try:
                        prime(growing, memo, interrupt=lambda: _waiting(job_fd))  # stops when told more
                    except Exception:  # noqa: BLE001 - an aid: the report reduces what is missing
                        memo = ReductionMemo()
        if request is not None:  # none: the run did not finish, no report
            known = len(cache.cycles)
            record = read_record(request["source"], cache=cache)
            if (early is not None and early[2] == request and early[0] == record
                    and early[1] == run_date(request["source"])):
                # the closed file holds the record the report was made from: written as made
                written = early[3].write()
            else:
                early = None
                written = write_report(request["source"], request["out_dir"], units=request["units"], record=record,
                                       memo=memo)
            answer = {"index": os.fspath(written.index), "files": [os.fspath(f) for f in written.files],
                      "summary": written.summary_text(), "cycles_from_snapshots": min(known, len(record.cycles)),
                      "made_at_close": early is not None}
            _write_all(result_fd, json.dumps(answer).encode())
    except BaseException:  # noqa: BLE001 - any failure: the command writes the report itself
        status = 1
    finally:
        os._exit(status)  # no atexit handlers, no flush of buffers copied from the parent
