"""numba's on-disk kernel cache, made stale when any file a kernel depends on changes.

numba (``@njit(cache=True)``) keys a kernel's cache on the content of the one file the kernel is
written in.  A kernel that calls a kernel of another file (``rig._chain_kernels`` calls
``hardware.recurrence._filter``; ``specimen._path_kernels`` calls ``specimen._kernels``) or reads
its module-level constants (``OPEN``, ``SLIP``, ...) has that code compiled *into* it, so after
an edit of the other file alone, numba still loads the caller's old machine code: the old callee
runs, silently.  With ``pip install -e`` and a ``git pull`` that touches only the callee's file,
the answers would then depend on which kernels happened to be cached.

:func:`install` puts three cache locators in front of numba's own, one for each place numba
keeps a cache (``NUMBA_CACHE_DIR``, the ``__pycache__`` beside the source, the user-wide cache
folder), for the files of virtual_lab (:data:`ROOTS`) only.  They keep numba's directory and file
names and stamp a kernel's cache with numba's own stamp (the content hash of its file) *and* the
content hashes of every file of :data:`ROOTS` that its file imports from, directly or through
other such files (:func:`dependency_files`; imports found by a regular expression on the source:
``from .x import ...``, ``from ..pkg import x``, ``import virtual_lab.x``), so an edit of any of
them recompiles the kernel once.  The closure is conservative (a dependency that is imported but
not used by any kernel also counts); the price of a false dependency is one recompile.

The stamps cost a few stat calls and one read of each dependency per process (hashes are kept
per (path, mtime, size), as numba does), and only in a process that loads a kernel.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
from pathlib import Path

#: package folders whose kernels get dependency-aware stamps (tests may add a folder)
ROOTS: list[str] = [os.path.dirname(os.path.abspath(__file__))]

_FROM = re.compile(r"^[ \t]*from[ \t]+([.\w]+)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)", re.MULTILINE)
_IMPORT = re.compile(r"^[ \t]*import[ \t]+([^\n#]*)", re.MULTILINE)
_NAME = re.compile(r"[A-Za-z_]\w*")


def _root_of(path: str) -> str | None:
    for root in ROOTS:
        if path == root or path.startswith(root + os.sep):
            return root
    return None


def _module_file(folder: str) -> str | None:
    """The source file of the module or package at ``folder`` (without ``.py``), if any."""
    if os.path.isfile(folder + ".py"):
        return folder + ".py"
    init = os.path.join(folder, "__init__.py")
    return init if os.path.isfile(init) else None


def _imports(path: str, root: str) -> list[str]:
    """Files under ``root`` that the module at ``path`` imports from."""
    text = Path(path).read_text(encoding="utf-8", errors="replace")
    here = os.path.dirname(path)
    package_name = os.path.basename(root)
    found: list[str] = []

    def add(folder: str, names: str = "") -> None:
        # ``from . import x``: x may be a module of the package; the package's own file counts
        # only for the names that are not modules
        subs = [_module_file(os.path.join(folder, name)) for name in _NAME.findall(names)]
        found.extend(sub for sub in subs if sub is not None)
        target = _module_file(folder)
        if target is not None and (not subs or None in subs):
            found.append(target)

    for match in _FROM.finditer(text):
        source, names = match.group(1), match.group(2)
        if source.startswith("."):
            dots = len(source) - len(source.lstrip("."))
            base = here
            for _ in range(dots - 1):
                base = os.path.dirname(base)
            rest = source[dots:]
            folder = os.path.join(base, *rest.split(".")) if rest else base
        elif source == package_name or source.startswith(package_name + "."):
            folder = os.path.join(root, *source.split(".")[1:])
        else:
            continue
        if _root_of(os.path.abspath(folder)) == root:
            add(folder, names)
    for match in _IMPORT.finditer(text):
        for item in match.group(1).split(","):
            dotted = item.strip().split(" ")[0]
            if dotted == package_name or dotted.startswith(package_name + "."):
                add(os.path.join(root, *dotted.split(".")[1:]))
    return found


@functools.lru_cache(maxsize=None)
def _imports_cached(path: str, root: str, mtime_ns: int, size: int) -> tuple[str, ...]:
    return tuple(sorted(set(_imports(path, root))))


def dependency_files(path: str | os.PathLike) -> tuple[str, ...]:
    """Every file under :data:`ROOTS` that the module at ``path`` imports from, transitively,
    ``path`` itself included (sorted).  A file outside :data:`ROOTS` has none but itself."""
    start = os.path.abspath(os.fspath(path))
    root = _root_of(start)
    if root is None:
        return (start,)
    seen, todo = {start}, [start]
    while todo:
        current = todo.pop()
        try:
            st = os.stat(current)
        except OSError:
            continue
        for dep in _imports_cached(current, root, st.st_mtime_ns, st.st_size):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return tuple(sorted(seen))


@functools.lru_cache(maxsize=None)
def _file_hash(path: str, mtime_ns: int, size: int) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def dependency_stamp(path: str | os.PathLike) -> tuple[tuple[str, str], ...]:
    """``(file relative to its root, content hash)`` of every dependency file of ``path``."""
    out = []
    for dep in dependency_files(path):
        try:
            st = os.stat(dep)
            digest = _file_hash(dep, st.st_mtime_ns, st.st_size)
        except OSError:
            digest = "missing"
        root = _root_of(dep)
        out.append((os.path.relpath(dep, root) if root else dep, digest))
    return tuple(out)


def _locator(base):
    """``base`` (a numba cache locator class) for the files of :data:`ROOTS`, with their
    dependencies in the stamp."""

    class Locator(base):
        def get_source_stamp(self):
            return (super().get_source_stamp(), dependency_stamp(self._py_file))

        @classmethod
        def from_function(cls, py_func, py_file):
            if _root_of(os.path.abspath(py_file)) is None:
                return None
            return super().from_function(py_func, py_file)

    Locator.__name__ = Locator.__qualname__ = "VirtualLab" + base.__name__
    return Locator


def install(numba) -> bool:
    """Put the dependency-aware locators in front of numba's; True if they are in place
    (False, nothing changed, for a numba whose caching is not shaped as expected)."""
    caching = getattr(getattr(numba, "core", None), "caching", None)
    if caching is None:
        import numba.core.caching as caching
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):
        return False
    if any(getattr(c, "_virtual_lab", False) for c in classes):
        return True
    ours = []
    for name in ("UserProvidedCacheLocator", "_UserProvidedCacheLocator", "InTreeCacheLocator",
                 "_InTreeCacheLocator", "UserWideCacheLocator", "_UserWideCacheLocator"):
        base = getattr(caching, name, None)
        if base is not None and base in classes and not any(issubclass(c, base) for c in ours):
            cls = _locator(base)
            cls._virtual_lab = True
            ours.append(cls)
    if not ours:
        return False
    impl._locator_classes = ours + classes
    return True


__all__ = ["ROOTS", "dependency_files", "dependency_stamp", "install"]
