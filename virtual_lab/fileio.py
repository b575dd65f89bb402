"""Atomic file writing shared by every layer (no project imports).

A file is written to a temporary sibling and renamed over its target (``os.replace``) only when
it is complete, so a reader never sees half a file and a failed write leaves the old file (or
none).  The temporary file of :func:`tempfile.mkstemp` is created with mode 0600; the finished
file gets the usual permissions, 0666 less the process umask, as ``open()`` would give it.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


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
        os.chmod(tmp, 0o666 & ~_umask())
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
