"""The rig's kernels compiled ahead of time: a protocol run without numba (issue 11, item 1).

Why
---
A protocol run calls about fifteen compiled kernels.  Through numba's just-in-time machinery, even
with every kernel in numba's on-disk cache, that costs about 0.7 s of CPU before the first cycle:
importing numba (0.22 s), its typing and lowering registries (0.3 s) and unpickling and linking the
cached machine code (0.2 s) — more than the whole run's own work (docs/performance.md, "Start-up").
Compiled ahead of time (numba's ``pycc``) into one C extension module, the same kernels load in a
few milliseconds and numba is never imported.

What
----
:data:`SIGNATURES_FILE` (``_aot_kernels.json``, committed) names the *entry* kernels — the ones
Python code calls in the shipped protocols' runs — with the argument types of their calls
and results (recorded by ``tests/regression/record_aot_signatures.py``: every shipped protocol but
the DEM one, on both shipped rigs; ``--check`` says whether the file is up to date).  ``virtual_lab._aot_build.build`` compiles them, each with its callees, into the extension module
``_virtual_lab_aot`` with numba's own compiler (the same numba IR, the same LLVM passes as the
JIT, for numba's generic target CPU of this architecture), under a folder whose name is a hash of
everything the machine code depends on: the content of every virtual_lab file the kernels' modules
import from (transitively, as :mod:`virtual_lab._kernel_cache` stamps numba's cache), the
signatures, numba's, NumPy's and Python's versions and the machine architecture.  An edit of any
such file therefore builds a new module instead of running stale code.

When
----
``VIRTUAL_LAB_AOT`` (environment): ``auto`` (default) — a protocol run (:func:`prepare`, through
``virtual_lab._numba.use_ahead_of_time`` in the protocol engine) uses the module; one that finds
it missing (once per install and source version) runs through numba's JIT and, when it exits,
starts the module's build in a detached child (the JIT's compile has filled numba's cache by then,
so the build is the module alone, about 15 s of CPU on the other core after the run; the next run
uses it; a build that failed leaves ``build-failed.txt`` in the version's folder, and later runs keep
to the JIT without trying again); ``wait`` — a run that finds it missing builds it first, in a child
process, and waits (about a minute: numba's compile of the kernels and the module; after a failure
too); ``off`` — never (the JIT, as
before); any other value is an InputError.  A build
that fails (no C compiler, say) is reported once on stderr and the run goes on with the JIT.

How a call is dispatched
------------------------
:class:`virtual_lab._numba.LazyKernel` asks :func:`entry` for its ahead-of-time function the
first time it is called compiled while numba is not imported.  An exported function converts its
arguments without checking them (a wrong dtype reads garbage), so each comes with a *guard*
generated from its signature: the argument count, and for every argument its Python type, and for
an array its dtype, dimension count, C-contiguity and — where the kernel may write — that it is
writeable (tuples element by element).  A call the guard refuses, or any call with keyword
arguments, goes to numba's dispatcher as before (numba is imported then).  Once numba is imported
for any reason the dispatchers take over (the kernel modules' names are rebound to them), so a
process never mixes the two for one kernel after that point.  The results are the same doubles:
``tests/unit/test_aot.py`` compares ahead-of-time and JIT kernels bit for bit, and
``tests/regression/compare_runs.py`` whole runs (it runs the command line, which uses the module).
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from .errors import InputError

MODULE_NAME = "_virtual_lab_aot"
AOT_VARIABLE = "VIRTUAL_LAB_AOT"
#: ``auto``: use the module; a process that finds it missing runs through numba's JIT and builds it
#: in the background when it exits (the JIT's compile then fills numba's cache, so the build is the
#: module alone, about 15 s); ``wait``: build it first and wait (benchmarks, a warm-up); ``off``: JIT
AOT_MODES = ("auto", "wait", "off")
SIGNATURES_FILE = Path(__file__).with_name("_aot_kernels.json")
_PACKAGE = Path(__file__).resolve().parent

_LOCK = threading.RLock()
_STATE: dict = {"module": None, "tried": False, "signatures": None, "warned": False}


def mode() -> str:
    value = os.environ.get(AOT_VARIABLE, "auto").strip().lower() or "auto"
    if value not in AOT_MODES:
        raise InputError(AOT_VARIABLE, os.environ.get(AOT_VARIABLE), "one of " + ", ".join(AOT_MODES))
    return value


# ============================================================================ signatures
#: type codes: scalars ``f8`` (float64), ``i8`` (int64), ``b1`` (bool), ``none`` (a result); arrays
#: ``DTYPE[NDIM LAYOUT]`` with ``r`` appended when read-only (``f8[1C]``, ``i8[2C]r``);
#: tuples as JSON lists of codes
_SCALARS = {"f8": "float64", "i8": "int64", "b1": "boolean"}
_DTYPES = {"f8": "float64", "i8": "int64", "b1": "bool_"}


def encode_type(t) -> object:
    """The code of a numba type (see :data:`_SCALARS`); ValueError for a type without one."""
    from numba.core import types

    if isinstance(t, types.BaseTuple):
        return [encode_type(x) for x in t.types]
    if t == types.none:
        return "none"
    if isinstance(t, types.Array):
        for code, name in _DTYPES.items():
            if t.dtype == getattr(types, name if name != "bool_" else "boolean"):
                if not t.aligned:
                    break
                return f"{code}[{t.ndim}{t.layout}]" + ("r" if not t.mutable else "")
        raise ValueError(f"no code for {t!r}")
    for code, name in _SCALARS.items():
        if t == getattr(types, name):
            return code
    raise ValueError(f"no code for {t!r}")


def decode_type(code):
    """The numba type of a code (inverse of :func:`encode_type`)."""
    from numba.core import types

    if isinstance(code, list):
        return types.Tuple(tuple(decode_type(c) for c in code))
    if code == "none":
        return types.none
    if code in _SCALARS:
        return getattr(types, _SCALARS[code])
    dtype, rest = code.split("[", 1)
    shape, flag = rest.split("]", 1)
    return types.Array(getattr(types, _SCALARS[dtype]), int(shape[:-1]), shape[-1], readonly=flag == "r")


def signatures() -> dict[str, list[dict]]:
    """``{"module:name": [{"args": [codes], "result": code}, ...]}`` from :data:`SIGNATURES_FILE`
    (the rig's kernels have one specialisation each)."""
    sigs = _STATE["signatures"]
    if sigs is None:
        with open(SIGNATURES_FILE, encoding="utf-8") as f:
            sigs = _STATE["signatures"] = json.load(f)["kernels"]
    return sigs


def export_name(key: str, index: int) -> str:
    module, name = key.split(":")
    return module.replace("virtual_lab.", "").replace(".", "__") + "__" + name + f"__{index}"


# ============================================================================ guards
def _guard_terms(code, expr: str, names: list) -> list[str]:
    """The guard's conditions on the argument ``expr`` of type ``code``; ``names`` collects the
    temporaries bound with ``:=`` (an element or an array's flags is read once)."""
    if isinstance(code, list):
        terms = [f"type({expr}) is tuple", f"len({expr}) == {len(code)}"]
        for i, c in enumerate(code):
            v = f"_v{len(names)}"
            names.append(v)
            sub = _guard_terms(c, v, names)
            sub[0] = sub[0].replace(v, f"({v} := {expr}[{i}])", 1)
            terms += sub
        return terms
    if code == "f8":
        return [f"type({expr}) in _FLOATS"]
    if code == "i8":
        return [f"type({expr}) in _INTS"]
    if code == "b1":
        return [f"type({expr}) in _BOOLS"]
    dtype, rest = code.split("[", 1)
    shape, flag = rest.split("]", 1)
    ndim, layout = int(shape[:-1]), shape[-1]
    if layout != "C":
        raise ValueError(f"guard for layout {layout!r}")
    f = f"_f{len(names)}"
    names.append(f)
    # an array numba allocated has an equal dtype that is not numpy's canonical instance
    terms = [f"type({expr}) is _ndarray", f"({expr}.dtype is _DT_{dtype} or {expr}.dtype == _DT_{dtype})",
             f"{expr}.ndim == {ndim}", f"({f} := {expr}.flags).c_contiguous"]
    if flag != "r":
        terms.append(f"{f}.writeable")
    return terms


def make_guard(codes: list):
    """``guard(*args) -> bool``: whether a call with ``args`` matches the signature ``codes``
    exactly as the exported function reads them (see the module's docstring)."""
    import numpy as np

    args = [f"a{i}" for i in range(len(codes))]
    terms = []
    names: list = []
    for code, arg in zip(codes, args):
        terms += _guard_terms(code, arg, names)
    body = " and ".join(terms) or "True"
    src = (f"def guard(*args):\n"
           f"    if len(args) != {len(codes)}:\n        return False\n"
           + (f"    {', '.join(args)}, = args\n" if args else "")
           + f"    return {body}\n")
    namespace = {"_ndarray": np.ndarray, "_DT_f8": np.dtype(np.float64), "_DT_i8": np.dtype(np.int64),
                 "_DT_b1": np.dtype(np.bool_), "_FLOATS": (float, np.float64),
                 "_INTS": (int, np.int64), "_BOOLS": (bool, np.bool_)}
    exec(compile(src, f"<aot guard {codes!r}>", "exec"), namespace)
    return namespace["guard"]


# ============================================================================ the module's key and place
def _module_files() -> list[str]:
    return sorted({k.split(":")[0] for k in signatures()})


def key() -> str:
    """Hash of everything the module's machine code depends on (see the module's docstring)."""
    from . import _kernel_cache
    import numpy

    h = hashlib.sha256()
    h.update(SIGNATURES_FILE.read_bytes())
    files = set()
    for module in _module_files():
        path = _PACKAGE.joinpath(*module.split(".")[1:]).with_suffix(".py")
        # the names are relative to their root already (a relpath of them would be resolved
        # against the working directory: before 2026-12-25 each working directory had its key)
        files.update(_kernel_cache.dependency_stamp(path))
    for name, digest in sorted(files):
        h.update(f"{name}={digest};".encode())
    numba_version = _numba_version()
    h.update(f"numba {numba_version}; numpy {numpy.__version__}; python {sys.version}; "
             f"{platform.machine()} {sys.platform}".encode())
    return h.hexdigest()[:20]


def _numba_version() -> str:
    """numba's version, from its ``_version.py`` (versioneer's record of it) without importing
    numba or ``importlib.metadata`` (20 ms of every run's start, issue 11): the file's hash,
    which changes with every release; "none" without numba (no build either)."""
    try:
        spec = importlib.util.find_spec("numba")
        origin = spec.origin if spec is not None else None
        if not origin:
            return "none"
        return hashlib.sha256((Path(origin).parent / "_version.py").read_bytes()).hexdigest()[:16]
    except (OSError, ImportError, ValueError):
        return "none"


def cache_root() -> Path:
    """Where built modules live: ``$NUMBA_CACHE_DIR/virtual_lab_aot`` if numba's cache folder is
    set, else the package's ``__pycache__/aot`` (numba's default place for its cache), else the
    user's cache folder when the package's is not writable."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return Path(env) / "virtual_lab_aot"
    here = _PACKAGE / "__pycache__" / "aot"
    try:
        here.mkdir(parents=True, exist_ok=True)
        if os.access(here, os.W_OK):
            return here
    except OSError:
        pass
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "virtual_lab" / "aot"


def module_path(k: str | None = None) -> Path:
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    return cache_root() / (k or key()) / (MODULE_NAME + suffix)


# ============================================================================ loading and calling
def _load(path: Path):
    spec = importlib.util.spec_from_file_location(MODULE_NAME, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def loaded():
    """The ahead-of-time module if it is built for this source and loadable, else None (looked
    up once a process)."""
    with _LOCK:
        if not _STATE["tried"]:
            _STATE["tried"] = True
            if mode() == "off":
                return None
            try:
                path = module_path()
                if path.exists():
                    _STATE["module"] = _load(path)
            except (ImportError, OSError):
                _STATE["module"] = None
        return _STATE["module"]


def entry(kernel) -> tuple:
    """``((guard, function), ...)`` of a lazy kernel's signatures in the ahead-of-time module;
    empty if it has none there or no module is loaded."""
    module = loaded()
    if module is None:
        return ()
    k = f"{kernel.__module__}:{kernel.__qualname__}"
    out = []
    for i, sig in enumerate(signatures().get(k, ())):
        fn = getattr(module, export_name(k, i), None)
        if fn is not None:
            out.append((make_guard(sig["args"]), fn))
    return tuple(out)


# ============================================================================ building (virtual_lab._aot_build)
def _ensure(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def prepare() -> bool:
    """True if this process's compiled kernel calls will use the ahead-of-time module.  When it
    is missing: in ``wait`` mode it is built first, in a child process (one process builds while
    the others wait for it, under a lock file beside the modules); in ``auto`` mode this process
    runs through numba's JIT and a detached child builds the module when this process exits
    (:func:`_build_at_exit`: the first run costs the JIT's compile only, about 45 s of CPU,
    instead of that and the module's 15 s on top; the next run finds the module).  Never raises
    for a failed build: the kernels then run through numba's JIT, as before."""
    chosen = mode()
    if chosen == "off":
        return False
    try:
        if chosen == "auto" and loaded() is None:
            signatures()  # a broken install (no signatures file) is said now, not by the child
            failed = failure_path()
            if failed.exists():  # tried for this source version and failed: not again at every exit
                if not _STATE["warned"]:
                    _STATE["warned"] = True
                    print(f"virtual_lab: the ahead-of-time build failed before ({_first_line(failed)}; {failed}); "
                          f"the kernels run through numba's JIT ({AOT_VARIABLE}=wait builds again)",
                          file=sys.stderr, flush=True)
                return False
            _build_at_exit()
            return False
        return _prepare()
    except OSError as exc:  # no signatures file, no writable cache folder, ...
        if not _STATE["warned"]:
            _STATE["warned"] = True
            print(f"virtual_lab: no ahead-of-time kernels ({exc}); the kernels run through numba's JIT",
                  file=sys.stderr, flush=True)
        return False


def _prepare() -> bool:
    if loaded() is not None:
        return True
    import fcntl

    path = module_path()
    root = _ensure(cache_root())
    with open(root / "build.lock", "a+b") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not path.exists():
                _build_in_child(path)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    with _LOCK:
        _STATE["tried"] = False
    return loaded() is not None


def _build_at_exit() -> None:
    """Start the module's build in a detached child when this process exits (once per process):
    after the run, so that the child's JIT compile of the kernels finds them in numba's cache and
    the two do not compete for the machine's cores.  The child takes the build lock itself and
    does nothing if another process has built the module meanwhile; its output goes to
    ``build.log`` beside the modules."""
    if _STATE.get("at_exit"):
        return
    _STATE["at_exit"] = True
    import atexit

    root = _ensure(cache_root())
    path = module_path()
    print("virtual_lab: this run uses numba's JIT; the rig's kernels will be compiled ahead of time in the "
          f"background when it ends (once per install and source version; log {root / 'build.log'})",
          file=sys.stderr, flush=True)
    atexit.register(_spawn_build, path, root)


def failure_path(k: str | None = None) -> Path:
    """The marker of a failed build for this source version (beside where its module would be):
    ``auto`` runs then keep to the JIT without starting the build again at each exit."""
    return module_path(k).parent / "build-failed.txt"


def _first_line(path: Path) -> str:
    try:
        return (path.read_text(encoding="utf-8", errors="replace").strip().splitlines() or ["no message"])[0]
    except OSError:
        return "no message"


def _spawn_build(path: Path, root: Path) -> None:
    if path.exists() or path.parent.joinpath("build-failed.txt").exists():
        return
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(_PACKAGE.parent)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env[AOT_VARIABLE] = "wait"
    code = "from virtual_lab import _aot; _aot.prepare()"
    try:
        with open(root / "build.log", "ab") as log:
            subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.DEVNULL, stdout=log,
                             stderr=log, start_new_session=True, close_fds=True)
    except OSError:  # no build this time; the next run tries again
        pass


def _build_in_child(path: Path) -> None:
    print("virtual_lab: compiling the rig's kernels ahead of time (once per install and source version; "
          "about a minute)", file=sys.stderr, flush=True)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(_PACKAGE.parent)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    proc = subprocess.run([sys.executable, "-m", "virtual_lab._aot_build", str(path)], env=env,
                          capture_output=True, text=True)
    marker = path.parent / "build-failed.txt"
    if proc.returncode == 0 and path.exists():
        marker.unlink(missing_ok=True)
        return
    last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
    try:  # later auto runs keep to the JIT instead of failing again at every exit
        path.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text(f"{last}\n\n{proc.stderr}", encoding="utf-8")
    except OSError:
        pass
    if not _STATE["warned"]:
        _STATE["warned"] = True
        print(f"virtual_lab: the ahead-of-time build failed ({last}); the kernels run through numba's JIT",
              file=sys.stderr, flush=True)


def explain(kernel, *args) -> list[str]:
    """The guard's terms that a call with ``args`` fails, for each of the kernel's signatures
    (diagnostics: why a call went to the JIT)."""
    import numpy as np

    k = f"{kernel.__module__}:{kernel.__qualname__}"
    out = []
    for sig in signatures().get(k, ()):
        codes = sig["args"]
        if len(args) != len(codes):
            out.append(f"{len(args)} arguments, not {len(codes)}")
            continue
        namespace = {"_ndarray": np.ndarray, "_DT_f8": np.dtype(np.float64), "_DT_i8": np.dtype(np.int64),
                     "_DT_b1": np.dtype(np.bool_), "_FLOATS": (float, np.float64),
                     "_INTS": (int, np.int64), "_BOOLS": (bool, np.bool_)}
        for i, (code, arg) in enumerate(zip(codes, args)):
            namespace[f"a{i}"] = arg
            for term in _guard_terms(code, f"a{i}", []):
                try:
                    if not eval(term, namespace):
                        out.append(term)
                except Exception as exc:  # noqa: BLE001 - a term after a failed one (a temporary unbound)
                    out.append(f"{term}: {type(exc).__name__}")
    return out
