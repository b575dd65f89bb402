"""The kernels' numba, imported only when a kernel is compiled, and an interpreted mode for small jobs.

Every module with compiled kernels does ``from .._numba import nb`` and decorates them with
``@nb.njit(...)`` (issue 11, item 1: start-up).

Lazy kernels
------------
``nb.njit(**options)`` returns a :class:`LazyKernel`: the Python function and its options,
without importing numba (``import numba`` and its first dispatch cost about 0.55 s of CPU, more
than a small curve costs interpreted).  numba is imported when a kernel must run compiled; at
that moment *every* registered kernel becomes a real numba dispatcher (``numba.njit(**options)``
of the same function: the same ``cache=True`` files, whose index keys on the function's file
and qualified name) and each loaded ``virtual_lab`` module's globals that name a lazy kernel
are rebound to its dispatcher — numba resolves a callee through its caller's ``__globals__``
when it compiles the caller, so callees must be dispatchers by then, and rebound names cost
nothing per call.  A lazy kernel still referenced elsewhere (a test's ``from ... import``)
forwards calls and attributes (``.py_func``, ``.signatures``, ``.overloads``, ...) to its
dispatcher.  Kernels defined after that moment are plain numba dispatchers.

Interpreted mode
----------------
Inside :func:`job` (``with job(work): ...``), when numba is not imported yet and ``work``, with
the work of the jobs run interpreted before in the process, is at most :data:`INTERPRETED_WORK`
(a curve's points x parameter sets x contact families, see ``specimen.drivers.work``), the
kernels run as their Python functions instead: numba is never imported.  They give the same
doubles as compiled: their ``np.cbrt``, ``np.expm1``, ``np.log1p``, ``np.exp`` and ``np.log``
are the C library's functions through Python's ``math`` module (numpy's ufuncs may use SIMD
approximations on AVX-512 CPUs, see ``specimen/_libm.py``; numba calls the C library), their
``math.pow`` and ``math.sqrt`` answer NaN or inf where the C library does instead of raising
(a NaN's sign and payload bits may differ), floating-point warnings are off (numba has none),
and numpy scalars are returned as Python numbers (as numba boxes them).  The kernels' source
keeps to what both sides compute alike: powers are ``math.pow`` (numba lowers ``x ** 2`` by
multiplication, CPython calls ``pow``; ``(-x) ** (2/3)`` is a complex number in CPython),
integer powers are written as products.  tests/unit/specimen/test_interpreted.py checks
interpreted against compiled bit for bit, and the kernels' source for what it may call.
Calls between interpreted kernels are plain Python calls (each kernel's interpreted function
sees its module's globals with the other kernels' interpreted functions in them).  Once numba
is imported, an interpreted job (``never``) swaps the kernel modules' class for the job's
duration so that ``K.kernel`` reads the lazy kernel (interpreted in that thread, compiled in
any other); Python code that reads a kernel from its own module's globals calls
:func:`called` (``_libm``).

``VIRTUAL_LAB_JIT`` (environment) or :func:`jit_mode` (a block) chooses: ``auto`` (the default:
interpreted for small jobs while numba is not imported — a notebook or a test suite that has
imported numba stays compiled), ``always`` (compiled), ``never`` (every job interpreted, even
large ones).  Code outside a :func:`job` (the rig, the protocol runs' cycles) is always compiled.

The BLAS check of numba's CPU target
------------------------------------
numba's CPU target imports ``numba.np.arraymath`` when it first refreshes its registries (at the
first dispatch of any ``@njit`` function).  That module runs ``_HAVE_BLAS = _check_blas()`` at
import, and ``_check_blas`` calls ``numba.np.linalg.ensure_blas()``, which imports
``scipy.linalg.cython_blas`` and with it all of scipy.linalg (about 0.2 s of CPU: issue 11, item 1;
docs/performance.md "Start-up").  ``_HAVE_BLAS`` only chooses how ``np.dot``, ``np.vdot`` and
friends are lowered *when a kernel uses them* (BLAS, or numba's own inner-product loop); no kernel
of virtual_lab does.  So when ``numba.np.arraymath`` is imported (by numba, whenever that is: a
command that imports kernels without calling one never pays for it), ``ensure_blas`` is replaced,
for that one import, by a check that scipy is installed (``importlib.util.find_spec``: scipy is a
base dependency of virtual_lab, so the answer is the one numba would have found), and then
restored, in ``numba.np.linalg`` and in arraymath's own binding.  A kernel that does use BLAS
still calls the real ``ensure_blas`` when it is typed, which imports scipy.linalg then, and checks
the LAPACK integer width as before.

The hook is an import finder for that one module, installed when this module is imported (before
numba, which it does not import) and removed when it has been used.  Guarded: an arraymath
already imported, a numba without ``numba.np.linalg.ensure_blas`` or a loader without
``exec_module`` gets numba's own import, and nothing else changes.
"""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import importlib.util
import math
import os
import sys
import threading
import types

import numpy as np

from .errors import InputError

from . import _kernel_cache

ARRAYMATH = "numba.np.arraymath"
JIT_VARIABLE = "VIRTUAL_LAB_JIT"
JIT_MODES = ("auto", "always", "never")
#: the largest job run interpreted in ``auto`` mode [work units: a curve's requested points x
#: parameter sets x contact families; ``specimen.drivers.work``].  Measured (docs/performance.md,
#: "Start-up", third pass; tests/benchmarks/bench_interpreted.py): 10 to 430 us of CPU a unit
#: interpreted (median 190 us, the most for Mindlin-Deresiewicz contacts on a proportional path)
#: against 0.51 s of CPU for numba's start-up (import, first dispatch, cached-kernel loads): the
#: crossover is 1,200 units at the dearest unit, 2,700 at the median; 1,000 keeps every
#: interpreted job cheaper than the start-up it saves.
INTERPRETED_WORK = 1000


# ============================================================================ the BLAS check
def _scipy_installed() -> None:
    """``ensure_blas`` for the one import of arraymath: ImportError (numba's "no BLAS") if scipy
    cannot be found, without importing it."""
    if importlib.util.find_spec("scipy") is None:
        raise ImportError("scipy 0.16+ is required for linear algebra")


def _exec_deferring_blas_check(exec_module):
    """``exec_module`` of arraymath's loader, run with ``numba.np.linalg.ensure_blas`` replaced."""

    def run(module):
        import numba.np.linalg as linalg

        real = getattr(linalg, "ensure_blas", None)
        if not callable(real):
            return exec_module(module)
        linalg.ensure_blas = _scipy_installed
        try:
            return exec_module(module)
        finally:
            linalg.ensure_blas = real
            if getattr(module, "ensure_blas", None) is _scipy_installed:
                module.ensure_blas = real

    return run


class _DeferBlasCheck(importlib.abc.MetaPathFinder):
    """Finds ``numba.np.arraymath`` as the path finder does, with its BLAS check deferred."""

    def find_spec(self, name, path=None, target=None):
        if name != ARRAYMATH:
            return None
        _remove_hook()
        spec = importlib.machinery.PathFinder.find_spec(name, path, target)
        loader = getattr(spec, "loader", None)
        if loader is not None and callable(getattr(loader, "exec_module", None)):
            loader.exec_module = _exec_deferring_blas_check(loader.exec_module)
        return spec


_HOOK = _DeferBlasCheck()


def _remove_hook() -> None:
    try:
        sys.meta_path.remove(_HOOK)
    except ValueError:
        pass


def _install_hook() -> bool:
    """True if arraymath's next import will defer the BLAS check (when this numba has
    ``numba.np.linalg.ensure_blas``: checked then); False (nothing changed) if it is already
    imported."""
    if ARRAYMATH in sys.modules:
        return False
    if _HOOK not in sys.meta_path:
        sys.meta_path.insert(0, _HOOK)
    return True


DEFERRED_BLAS_CHECK = _install_hook()

# ============================================================================ modes and jobs
_TLS = threading.local()  # .interpreted: depth of interpreted jobs; .mode: a jit_mode() block


def _env_mode() -> str:
    mode = os.environ.get(JIT_VARIABLE, "auto").strip().lower() or "auto"
    if mode not in JIT_MODES:
        raise InputError(JIT_VARIABLE, os.environ.get(JIT_VARIABLE), "one of " + ", ".join(JIT_MODES))
    return mode


def current_mode() -> str:
    """The mode in force: a :func:`jit_mode` block's, else ``VIRTUAL_LAB_JIT``'s (default auto)."""
    return getattr(_TLS, "mode", None) or _env_mode()


@contextlib.contextmanager
def jit_mode(mode: str):
    """``with jit_mode("never"): ...`` — the mode of the jobs started in the block (this thread)."""
    if mode not in JIT_MODES:
        raise InputError("jit mode", mode, "one of " + ", ".join(JIT_MODES))
    old = getattr(_TLS, "mode", None)
    _TLS.mode = mode
    try:
        yield
    finally:
        _TLS.mode = old


def interpreted_now() -> bool:
    """Whether kernels called now run interpreted (inside an interpreted :func:`job`)."""
    return getattr(_TLS, "interpreted", 0) > 0


def runs_interpreted(work: float) -> bool:
    """Whether a job of ``work`` units would run interpreted (see the module's docstring)."""
    if interpreted_now():
        return True
    mode = current_mode()
    if mode == "never":
        return True
    if mode == "always":
        return False
    return "numba" not in sys.modules and _SPENT[0] + work <= INTERPRETED_WORK


#: work run interpreted so far in ``auto`` mode, this process: once the small jobs together reach
#: :data:`INTERPRETED_WORK`, the next ones are compiled (many small curves in a loop pay numba's
#: start-up once rather than the interpreter's cost for ever: at most the start-up is lost)
_SPENT = [0.0]


@contextlib.contextmanager
def job(work: float):
    """The kernels called in the block run interpreted if :func:`runs_interpreted` (``work``);
    yields that answer.  A job inside an interpreted job is interpreted."""
    if not runs_interpreted(work):
        yield False
        return
    if not interpreted_now() and current_mode() == "auto":
        with _LOCK:
            _SPENT[0] += work
    _TLS.interpreted = getattr(_TLS, "interpreted", 0) + 1
    swapped = _interpreting_modules(+1)
    try:
        yield True
    finally:
        if swapped:
            _interpreting_modules(-1)
        _TLS.interpreted -= 1


class _InterpretingModule(types.ModuleType):
    """A kernel module during an interpreted job after :func:`materialise`: its attributes that
    are dispatchers read as their lazy kernels, whose calls run interpreted in that job's thread
    and compiled in any other.  (numba reads ``__globals__`` itself and still sees the
    dispatchers; the class is swapped only for the job, so no attribute costs more elsewhere.)"""

    def __getattribute__(self, name):
        value = super().__getattribute__(name)
        kernel = _BY_DISPATCHER.get(id(value))
        return value if kernel is None else kernel


_SWAPPED = [0]  # interpreted jobs running (every thread)


def _interpreting_modules(step: int) -> bool:
    """Count an interpreted job in (+1) or out (-1); the first in swaps the kernel modules' class,
    the last out restores it.  False (not counted) before :func:`materialise`."""
    with _LOCK:
        if _numba is None:  # the modules hold lazy kernels: nothing to swap
            return False
        before = _SWAPPED[0]
        _SWAPPED[0] = before + step
        if (before == 0) == (step > 0):
            cls = _InterpretingModule if step > 0 else types.ModuleType
            for name in {k.__module__ for k in _REGISTRY}:
                module = sys.modules.get(name)
                if module is not None:
                    module.__class__ = cls
        return True


def called(kernel):
    """What a call of ``kernel`` (a lazy kernel or its dispatcher) from Python runs now: the lazy
    kernel inside an interpreted job (interpreted), else ``kernel`` itself.  For Python code
    that reads a kernel from its own module's globals."""
    if getattr(_TLS, "interpreted", 0) > 0:
        lazy = _as_lazy(kernel)
        if lazy is not None:
            return lazy
    return kernel


# ============================================================================ the interpreted functions
def _pow(x, y):
    """``x ** y`` of doubles as the C library's ``pow`` gives it (numba's ``**`` and
    ``math.pow``): NaN or inf where ``math.pow`` raises."""
    try:
        return math.pow(x, y)
    except (ValueError, OverflowError):
        with np.errstate(all="ignore"):
            # numpy's scalar power is the C library's pow (not a SIMD loop)
            return float(np.float64(x) ** np.float64(y))


def _guarded(fn, pole=None):
    """``fn`` with the C library's results where Python's ``math`` raises: inf on overflow; on a
    domain error -inf at the function's ``pole`` (log at 0, log1p at -1), NaN elsewhere."""

    def guarded(x):
        try:
            return fn(x)
        except OverflowError:
            return math.inf
        except ValueError:
            return -math.inf if x == pole else math.nan

    guarded.__name__ = "_" + fn.__name__
    return guarded


_sqrt = _guarded(math.sqrt)
_log = _guarded(math.log, 0.0)
_log1p = _guarded(math.log1p, -1.0)
_exp = _guarded(math.exp)
_expm1 = _guarded(math.expm1)


class _Namespace(types.ModuleType):
    """``base``'s attributes with some replaced (the interpreted kernels' ``np`` and ``math``)."""

    def __init__(self, base, overrides: dict):
        super().__init__(base.__name__)
        self.__dict__.update({k: v for k, v in vars(base).items() if not k.startswith("__")})
        self.__dict__.update(overrides)
        self._base = base

    def __getattr__(self, name):  # what numpy loads on first use
        return getattr(self._base, name)


#: numpy and math as the interpreted kernels see them: the scalar functions numba takes from the
#: C library are the C library's (math), with numba's answers where math raises
_PY_NUMPY = _Namespace(np, {"cbrt": math.cbrt, "expm1": _expm1, "log1p": _log1p, "exp": _exp, "log": _log})
_PY_MATH = _Namespace(math, {"pow": _pow, "sqrt": _sqrt, "log": _log, "log1p": _log1p, "exp": _exp,
                             "expm1": _expm1})
_PY_GLOBALS: dict[str, dict] = {}


def _interpreted_globals(module_name: str) -> dict:
    """The globals of a module's interpreted kernels: the module's, with numpy and math as above
    and every kernel (lazy or materialised) as its interpreted function.  Built once, after the
    module was imported (the first interpreted call)."""
    g = _PY_GLOBALS.get(module_name)
    if g is not None:
        return g
    g = _PY_GLOBALS[module_name] = {}  # first: kernels of this module refer to it while it fills
    for key, value in list(vars(sys.modules[module_name]).items()):
        kernel = _as_lazy(value)
        if kernel is not None:
            value = kernel.python()
        elif value is np:
            value = _PY_NUMPY
        elif value is math:
            value = _PY_MATH
        g[key] = value
    return g


def _box(value):
    """A numpy scalar as the Python number numba returns (tuples element by element)."""
    if isinstance(value, np.generic):
        return value.item()
    if type(value) is tuple:
        return tuple(_box(v) for v in value)
    return value


# ============================================================================ lazy kernels
_REGISTRY: list["LazyKernel"] = []
_BY_DISPATCHER: dict[int, "LazyKernel"] = {}
_LOCK = threading.RLock()
_numba = None  # the numba module, once the kernels are materialised


class LazyKernel:
    """An ``@nb.njit`` kernel before numba is imported (see the module's docstring)."""

    def __init__(self, py_func, options: dict):
        self.py_func = py_func
        self.options = dict(options)
        self.dispatcher = None
        self._python = None
        self._aot = None  # ((guard, function), ...) of virtual_lab._aot, once looked up
        for name in ("__module__", "__name__", "__qualname__", "__doc__"):
            setattr(self, name, getattr(py_func, name, None))
        self.__wrapped__ = py_func

    def python(self):
        """The interpreted function: ``py_func`` over :func:`_interpreted_globals`."""
        if self._python is None:
            f = self.py_func
            self._python = types.FunctionType(f.__code__, _interpreted_globals(f.__module__), f.__name__,
                                              f.__defaults__, f.__closure__)
            self._python.__kwdefaults__ = f.__kwdefaults__
            self._python.__qualname__ = f.__qualname__
        return self._python

    def compiled(self):
        """The numba dispatcher (every kernel is materialised the first time)."""
        if self.dispatcher is None:
            materialise()
        return self.dispatcher

    def __call__(self, *args, **kwargs):
        if getattr(_TLS, "interpreted", 0) > 0:
            with np.errstate(all="ignore"):
                return _box(self.python()(*args, **kwargs))
        dispatcher = self.dispatcher
        if dispatcher is None:
            aot = self._aot
            if aot is None:
                aot = self._aot = _aot_entry(self)
            if not kwargs:
                for guard, function in aot:
                    if guard(*args):
                        return function(*args)
            dispatcher = self.compiled()
        return dispatcher(*args, **kwargs)

    def __getattr__(self, name):  # .signatures, .overloads, .nopython_signatures, .stats, ...
        if name.startswith("__") or name in ("dispatcher", "py_func", "options", "_python", "_aot"):
            raise AttributeError(name)
        return getattr(self.compiled(), name)

    def __reduce__(self):
        return (_lookup, (self.__module__, self.__qualname__))

    def __repr__(self) -> str:
        state = "compiled" if self.dispatcher is not None else "lazy"
        return f"<{state} kernel {self.__module__}.{self.__qualname__}>"


def _aot_entry(kernel) -> tuple:
    """The kernel's ahead-of-time functions (``virtual_lab._aot``; empty without a module)."""
    from . import _aot

    try:
        return _aot.entry(kernel)
    except (OSError, ValueError, KeyError):
        return ()


def use_ahead_of_time() -> bool:
    """Whether this process's compiled kernel calls will use the ahead-of-time module
    (``virtual_lab._aot``), building it first if it is missing (``virtual_lab._aot.prepare``);
    False once the kernels are numba dispatchers (numba imported for another reason)."""
    if _numba is not None:
        return False
    from . import _aot

    return _aot.prepare()


def _lookup(module: str, qualname: str):
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def _as_lazy(value):
    if type(value) is LazyKernel:
        return value
    if _numba is not None:
        return _BY_DISPATCHER.get(id(value))
    return None


_DEPENDENCY_STAMPS = [False]


def dependency_stamps() -> bool:
    """True once numba is imported with virtual_lab's dependency-aware cache stamps in place
    (``virtual_lab._kernel_cache``)."""
    return _DEPENDENCY_STAMPS[0]


def materialise():
    """Import numba, make every registered kernel a dispatcher and rebind the loaded virtual_lab
    modules' names of lazy kernels to their dispatchers (idempotent)."""
    global _numba
    with _LOCK:
        if _numba is not None:
            return _numba
        import numba

        # before the first dispatcher: its cache is stamped with the files its file imports from
        _DEPENDENCY_STAMPS[0] = _kernel_cache.install(numba)
        for kernel in _REGISTRY:
            kernel.dispatcher = numba.njit(**kernel.options)(kernel.py_func)
            _BY_DISPATCHER[id(kernel.dispatcher)] = kernel
        for name, module in list(sys.modules.items()):
            if module is None or not (name == "virtual_lab" or name.startswith("virtual_lab.")):
                continue
            d = vars(module)
            for key, value in list(d.items()):
                if type(value) is LazyKernel:
                    d[key] = value.dispatcher
        _numba = numba
        return numba


class _LazyNumba:
    """``nb``: ``nb.njit(...)`` lazy until :func:`materialise`, a numba dispatcher after; any
    other attribute is numba's (importing it)."""

    def njit(self, *args, **options):
        if args and not callable(args[0]):  # explicit signatures: compiled now
            return materialise().njit(*args, **options)

        def decorate(func):
            with _LOCK:
                kernel = LazyKernel(func, options)
                _REGISTRY.append(kernel)
                if _numba is None:
                    return kernel
                # after materialise(): a plain dispatcher, still known to the interpreted mode
                kernel.dispatcher = _numba.njit(**options)(func)
                _BY_DISPATCHER[id(kernel.dispatcher)] = kernel
                return kernel.dispatcher

        if args:
            return decorate(args[0])
        return decorate

    def __getattr__(self, name):
        return getattr(materialise(), name)


nb = _LazyNumba()

__all__ = ["nb", "DEFERRED_BLAS_CHECK", "JIT_VARIABLE", "JIT_MODES", "INTERPRETED_WORK", "LazyKernel", "job", "called",
           "jit_mode", "runs_interpreted", "interpreted_now", "current_mode", "materialise", "dependency_stamps",
           "use_ahead_of_time"]
