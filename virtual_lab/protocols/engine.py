"""The replay engine: a protocol on a rig → an incrementally written run file.

:func:`run_protocol` compiles the protocol to its command stream (:mod:`.program`), builds the
specimen (:func:`virtual_lab.specimen.factory.make_specimen`) and the rig, writes the start
block — with the rig's operator data sheet (``Rig.operator_sheet``) and the scene's fidelity
(:class:`~.scene.SceneFidelity`) — and hands the stream to
the dispatcher (:mod:`.dispatcher`), which makes the scene decisions (specimen-only cycles,
shakedown jumps, the whole chain for recorded cycles).

The run file is written with :class:`~virtual_lab.records.RecordWriter` in journal mode:
after every recorded cycle and reading, the file on disk and its journal beside it
(``<file>.journal``, removed at the close) hold everything done so far (a recorded cycle and
the reading taken right after it are published as one journal entry), and ``read_record``
reads the two as one record; a kill at any moment leaves the last published entry;
``resume=True`` replays the protocol silently (deterministically: the same seed gives the
same specimen path) up to what the file and its journal hold, then continues writing it.
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import _numba
from ..errors import InputError
from ..events import Event
from ..fileio import partial_path, write_lock
from ..records import Calibration, Channel, RecordWriter, Start, read_record
from ..records.hdf5 import journal_generation
from ..rig.rig import Rig
from ..rig.rigfile import RigSpec
from ..specimen.factory import make_specimen
from .commands import SetPermanentLaw, SetPorePressures
from .dispatcher import Dispatcher
from .program import Program, compile_protocol
from .scene import SceneFidelity, scene_fidelity_of, surrogate_calibration, surrogate_to_start
from .steps import Protocol


@dataclass
class RunSummary:
    path: str
    exit_status: str
    reason: str
    repetitions: int
    simulated_time: float  # [s]
    recorded: int
    readings: int
    rows: list[dict] = field(default_factory=list)
    factorial_rows: list[dict] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    scene: SceneFidelity | None = None


def software_versions():
    import h5py
    import scipy

    from ..version import __version__

    return {"virtual_lab": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "h5py": h5py.__version__, "python": platform.python_version()}


class _Sink:
    """Where results go: the writer, or nowhere while a resume replays what the file holds."""

    def __init__(self, writer, skip_cycles=0, skip_readings=0):
        self.writer = writer
        self.skip_cycles = skip_cycles
        self.skip_readings = skip_readings
        self.n_cycles = 0
        self.n_readings = 0

    def cycle(self, cycle, truth, events=(), reading_follows=False):
        """``reading_follows``: the next command reads the burette and dial (no cycle between),
        so the cycle waits for that reading and the two are published as one snapshot."""
        self.n_cycles += 1
        self.writer.add_events(events)  # published with the cycle (or the next publish)
        if self.n_cycles > self.skip_cycles:
            self.writer.append(cycle, truth, publish=not reading_follows)
            return True
        return False

    def reading(self, reading, events=()):
        self.n_readings += 1
        self.writer.add_events(events)
        if self.n_readings > self.skip_readings:
            self.writer.add_reading(reading)
        else:  # replayed: nothing new but events (and a held cycle, if any); a no-op otherwise
            self.writer.publish()


def run_protocol(protocol: Protocol, rig: RigSpec, out: str | os.PathLike, *, seed: int = 0, fidelity: str = "auto",
                 resume: bool = False, overwrite: bool = False, quiet: bool = True, progress=None,
                 on_publish=None) -> RunSummary:
    """Replay ``protocol`` on the rig described by ``rig``; write the run file ``out``.

    Parameters
    ----------
    protocol : a parsed protocol (:func:`virtual_lab.protocols.parser.load_protocol`)
    rig      : a rig description (:func:`virtual_lab.rig.rigfile.load_rig`); the rig itself is
               built around the protocol's specimen
    out      : run file to write (HDF5 record; must not exist unless ``resume`` or ``overwrite``)
    seed     : integer >= 0 seeding every noise source; the same seed gives a bit-identical file
    fidelity : ``"auto"`` (model only what each cycle needs: unrecorded cycles through the
               specimen only, shaken-down cycles jumped) or ``"full"`` (every cycle through the
               hydraulic pulse, no jumps), see :mod:`virtual_lab.protocols.scene`
    resume   : continue the interrupted run file ``out`` (or its unfinished replacement
               ``<stem>.partial<suffix>``, :func:`virtual_lab.fileio.partial_path`), which must have
               been made with the same protocol text, rig, seed and scene fidelity
    overwrite: replace an existing ``out``: the new run is written to the partial file and renamed
               over ``out`` only when it has finished (an interrupted one leaves ``out`` as it was)
    quiet    : no progress bar
    progress : optional callable ``progress(repetitions, simulated_time [s])`` after every cycle
    on_publish: optional callable ``on_publish(path, n_cycles)`` after every publish of the run
               file (:class:`~virtual_lab.records.hdf5.RecordWriter`, journal mode): ``path`` is the
               file being written (the partial file while replacing ``out``), ``n_cycles`` the
               recorded cycles ``read_record(path)`` reads back (the file and its journal); it
               must not raise

    Returns a :class:`RunSummary` (exit status and reason, repetitions, simulated time [s],
    records and readings written, recorded-cycle rows, factorial curves, events, scene).
    A specimen failure is a result (``exit_status="failed"``), not an exception.

    Raises :class:`~virtual_lab.errors.InputError` for a bad seed or fidelity, an existing
    ``out`` without ``resume`` or ``overwrite``, a resume that does not match, or a run file
    another process is writing (:func:`virtual_lab.fileio.write_lock`); Ctrl-C closes the file
    as ``"aborted"`` and propagates KeyboardInterrupt.
    """
    spec = rig
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("--seed", seed, "an integer >= 0")
    if overwrite and resume:
        raise InputError("--overwrite", True, "not together with --resume")
    scene = SceneFidelity.for_policy(fidelity, spec.fidelity)
    out = Path(out)
    _numba.use_ahead_of_time()  # the rig's kernels compiled ahead of time: no numba in the run (issue 11)
    with write_lock(out):  # one writer per run file (and its partial file)
        return _run_locked(protocol, spec, out, int(seed), scene, resume, overwrite, quiet, progress, on_publish)


def _run_locked(protocol, spec, out: Path, seed: int, scene, resume, overwrite, quiet, progress,
                on_publish=None) -> RunSummary:
    partial = partial_path(out)
    work, old = out, None  # work: the file written (the partial file while replacing ``out``)
    if resume:
        work = partial if partial.exists() else out
        old = _resumable(work, protocol, spec, seed, scene)
        if old.stop is not None and old.stop.exit_status in ("success", "failed"):
            if work != out:
                os.replace(work, out)
            return RunSummary(str(out), old.stop.exit_status, "already finished: " + old.stop.reason, 0, 0.0,
                              len(old.cycles), len(old.readings), scene=scene)
    elif out.exists():
        if not overwrite:
            raise InputError("--out", str(out), "a new file (use --resume to continue this one, --overwrite to "
                             "replace it)")
        work = partial
        partial.unlink(missing_ok=True)  # an earlier unfinished replacement: replaced in its turn
    out.parent.mkdir(parents=True, exist_ok=True)

    program = compile_protocol(protocol)
    specimen = _specimen(program) if program.needs_rig else None
    try:
        the_rig = Rig(spec, specimen, program.initial_sigma3, seed=int(seed)) if specimen is not None else None
        start = start_block(program, spec, the_rig, int(seed), scene)
        if old is not None:
            writer, sink = _reopen(work, old)
            writer.on_publish = on_publish
        else:
            channels = the_rig.channels if the_rig else {"load": Channel("load", "force", Calibration(1.0))}
            writer = RecordWriter(work, start, channels, on_publish=on_publish, journal=True)
            sink = _Sink(writer)
        dispatcher = Dispatcher(program, the_rig, sink, scene, quiet, progress)
        try:
            dispatcher.run()
        except KeyboardInterrupt:
            writer.add_events(dispatcher.pending_events())
            writer.close("aborted", "KeyboardInterrupt")
            raise
        except Exception as exc:
            writer.add_events(dispatcher.pending_events())
            writer.close("failed", f"{type(exc).__name__}: {exc}")
            raise
        finally:
            dispatcher.close_progress()
        writer.add_events(dispatcher.pending_events())
        writer.close(dispatcher.status, dispatcher.reason)
        if work != out:  # the replacement is complete: only now does it take the old file's place
            os.replace(work, out)
        return RunSummary(str(out), dispatcher.status, dispatcher.reason, dispatcher.repetitions, dispatcher.time,
                          sink.n_cycles, sink.n_readings, dispatcher.rows, dispatcher.factorial_rows, dispatcher.all_events,
                          scene)
    finally:
        # a DEM specimen holds a LAMMPS instance and a scratch folder until closed: closed when
        # the run ends, however it ends (the arrays' models have nothing to close)
        close = getattr(specimen, "close", None)
        if close is not None:
            close()


def _specimen(program: Program):
    """The protocol's specimen; a DEM specimen comes with its surrogate, calibrated at the
    protocol's stresses, when some load cycles are not recorded (:func:`~.scene.surrogate_calibration`)."""
    step = program.protocol.specimen()
    options = step.factory_options()
    if options["model"] == "dem":
        options["surrogate"] = surrogate_calibration(program, step)
    return make_specimen(**options)


def start_block(program: Program, spec: RigSpec, rig: Rig | None, seed: int, scene: SceneFidelity) -> Start:
    """The run file's start block: texts, versions, seed, models, the operator's data sheet
    (with a rig) and the scene fidelity."""
    protocol = program.protocol
    permanent, pore = program.first(SetPermanentLaw), program.first(SetPorePressures)
    start = Start(
        source="synthetic", rig_text=spec.text, protocol_text=protocol.text,
        software_versions=software_versions(), seed=seed,
        metadata={"protocol": protocol.name, "rig": spec.name,
                  "models": {"specimen": protocol.specimen().model,
                             "permanent strain": permanent.description() if permanent else "none",
                             "pore pressure": pore.description() if pore else "none (total stresses)"},
                  "specimen": dict(vars(protocol.specimen())),
                  "initial confining pressure [Pa]": program.initial_sigma3},
        specimen=rig.specimen_block() if rig else None,
    )
    if rig is not None:  # the operator's data sheet: cell, compliance, σ3 by cycle label, soil
        sheet = rig.operator_sheet(confining=program.confining_by_label)
        start = replace(start, metadata={**start.metadata, **sheet.to_metadata()})
        if hasattr(rig.specimen, "calibration"):  # a DEM specimen and its surrogate
            start = surrogate_to_start(start, rig.specimen.record())
    return scene.to_start(start)


def _resumable(out: Path, protocol: Protocol, spec: RigSpec, seed: int, scene: SceneFidelity):
    """The run file ``out`` read back, if this run may continue it; else an InputError naming
    what differs (the file is left alone)."""
    if not out.exists():
        raise InputError("--resume", str(out), "an existing run file to continue")
    old = read_record(out)
    differs = []
    if old.start.protocol_text != protocol.text:
        differs.append("protocol text")
    if old.start.rig_text != spec.text:
        differs.append("rig file text")
    if old.start.seed != seed:
        differs.append(f"seed {old.start.seed} -> {seed}")
    was = scene_fidelity_of(old.start)
    if was is None:
        differs.append("scene fidelity (none recorded)")
    else:
        differs += [f"scene fidelity {d}" for d in was.differences(scene)]
    if differs:
        raise InputError("--resume", str(out), "a run file made with the same protocol, rig, seed and scene fidelity; "
                         "this one differs in: " + "; ".join(differs))
    return old


def _reopen(out: Path, old):
    """A writer continuing ``old`` (the run file ``out`` and its journal, as read): a file of the
    next generation holding its cycles and readings replaces it in one rename, then the old
    journal is removed (RecordWriter ``initial``); the sink skips what the silent replay makes again."""
    # events are not copied: the silent replay regenerates every one of them, in order
    writer = RecordWriter(out, old.start, old.channels, overwrite=True, journal=True,
                          generation=journal_generation(out) + 1, initial=old)
    return writer, _Sink(writer, len(old.cycles), len(old.readings))
