"""Writing output files safely, shared by every layer (imports only ``virtual_lab.errors``).

* :func:`atomic_path`, :func:`write_text`, :func:`write_bytes`: a file is written to a temporary
  sibling and renamed over its target (``os.replace``) only when it is complete, so a reader never
  sees half a file and a failed write leaves the old file (or none).  The temporary file of
  :func:`tempfile.mkstemp` is created with mode 0600; the finished file gets the usual
  permissions, 0666 less the process umask, as ``open()`` would give it.
* :func:`check_output_file`, :func:`check_output_folder`: the one check of an output path that
  every command makes *before any work* (a directory where a file is wanted, a file where a
  folder is wanted, a folder that cannot be created or written, /proc; an existing output without
  ``--overwrite``), raising :class:`~virtual_lab.errors.InputError` naming the option.
* :func:`partial_path`: where a run that replaces an existing file writes until it is complete.
* :func:`write_lock`: an exclusive lock (``fcntl.flock``) on ``<file>.lock`` while a process
  writes a file, naming the process that holds it; the kernel drops it when its holder dies, so a
  lock left by a killed process never blocks.

The output policy (docs/reliability.md "Output files"): a command never replaces an existing
output unless it is given ``--overwrite``, and then only once the new output is complete.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError

#: file systems of the kernel, never a place for results (a write there fails or does harm)
PSEUDO_FILE_SYSTEMS = ("/proc", "/sys", "/dev")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def usual_mode() -> int:
    """The mode ``open()`` gives a new file: 0666 less the process umask."""
    return 0o666 & ~_umask()


@contextmanager
def atomic_path(path, *, fsync: bool = True):
    """``with atomic_path(p) as tmp: write tmp`` — ``p`` appears, whole, when the block ends
    without an exception (the temporary file is removed otherwise)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        if fsync:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.chmod(tmp, usual_mode())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding=encoding)
    return Path(path)


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


# --------------------------------------------------------------------------- output paths
def _pseudo(path: Path) -> bool:
    text = os.path.abspath(path)
    return any(text == root or text.startswith(root + os.sep) for root in PSEUDO_FILE_SYSTEMS)


def _check_folder_writable(folder: Path, option: str, value: str) -> None:
    """``folder`` exists as a directory, or can be made (its nearest existing ancestor is a
    directory a file can be created in: tried with a temporary file, which also catches
    read-only file systems and permissions that ``os.access`` misjudges for root)."""
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(option, value, f"a path in a folder ({existing} is a file, not a folder)")
    try:
        fd, probe = tempfile.mkstemp(dir=existing, prefix=".vl-probe-")
    except OSError as exc:
        raise InputError(option, value, f"a path in a folder you may write to ({existing}: "
                         f"{exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def check_output_file(path, option: str = "--out", *, overwrite: bool = False) -> Path:
    """Check before any work that the output file ``path`` can be written: not a directory, not
    a device or other special file, not under /proc, /sys or /dev, in a folder that exists or can
    be made and can be written; an existing file only with ``overwrite``.  Returns the path."""
    value = os.fspath(path)
    path = Path(path)
    if _pseudo(path):
        raise InputError(option, value, "a path outside " + ", ".join(PSEUDO_FILE_SYSTEMS))
    if path.is_dir():
        raise InputError(option, value, "a file path (this is a directory)")
    if path.exists() and not path.is_file():
        raise InputError(option, value, "a regular file path (this is a special file)")
    if path.exists() and not overwrite:
        raise InputError(option, value, "a file that does not exist yet (or --overwrite to replace it)")
    _check_folder_writable(path.parent, option, value)
    return path


def check_output_folder(path, option: str = "--out", *, names=(), any_file: bool = False,
                        overwrite: bool = False) -> Path:
    """Check before any work that ``path`` can be the output folder: not a file, not under /proc,
    /sys or /dev, existing or creatable, writable.  Without ``overwrite`` it must not hold any of
    ``names`` (the files the command writes) nor, with ``any_file``, anything at all.  Returns
    the path."""
    value = os.fspath(path)
    path = Path(path)
    if _pseudo(path):
        raise InputError(option, value, "a folder outside " + ", ".join(PSEUDO_FILE_SYSTEMS))
    if path.exists() and not path.is_dir():
        raise InputError(option, value, "a folder (this is a file)")
    _check_folder_writable(path, option, value)
    if path.is_dir() and not overwrite:
        there = [name for name in names if (path / name).exists()]
        if there:
            raise InputError(option, value, f"a folder without {there[0]} (or --overwrite to replace it)")
        if any_file and any(path.iterdir()):
            raise InputError(option, value, "an empty or new folder (or --overwrite to replace its files)")
    return path


def partial_path(path) -> Path:
    """``run.h5`` -> ``run.partial.h5``: where a run replacing an existing file writes until it
    is complete (then it is renamed over the old file)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.partial{path.suffix}")


# --------------------------------------------------------------------------- lock
def lock_path(path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".lock")


@contextmanager
def write_lock(path, option: str = "--out"):
    """Hold an exclusive lock on ``path`` (``<path>.lock``, ``fcntl.flock``) for the block.

    The lock file records the holder (PID, host, start time); a second writer is refused with an
    InputError naming ``path`` and the holder.  The kernel releases a flock when its process
    dies, so the lock file a killed process leaves behind does not block anyone; the file is
    removed when the block ends.  (Advisory: it keeps virtual_lab processes apart, not others.)
    """
    path = Path(path)
    lock = lock_path(path)
    _check_folder_writable(lock.parent, option, os.fspath(path))
    lock.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 400).decode("utf-8", "replace").strip() or "another process"
            os.close(fd)
            raise InputError(option, os.fspath(path), f"a file no other process is writing: {path} is being "
                             f"written by {holder} (lock {lock})") from None
        try:  # the holder before us may have removed the file we opened: lock the one at the path
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"PID {os.getpid()} on host {os.uname().nodename} since "
                     f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}\n".encode())
        yield lock
    finally:
        try:
            os.unlink(lock)
        except FileNotFoundError:
            pass
        os.close(fd)
