"""The rig's kernels compiled ahead of time (virtual_lab/_aot.py; issue 11, item 1).

The exported functions read their arguments without checking them, so the guards must refuse
every call the exported function would misread (the JIT then runs it); the exported functions
must give the JIT's doubles; and a process that finds the module must run without numba.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from virtual_lab import _aot, _numba
from virtual_lab.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
#: a few entry kernels for the build test: one with a tuple result, one writing into its
#: argument (result none), one plain reduction — enough to exercise boxing both ways
SUBSET = ("virtual_lab.hardware.recurrence:abs_max", "virtual_lab.specimen._libm:_cbrt",
          "virtual_lab.hardware.load_path:_natural_spline")


def _ro(x):
    x = np.array(x, dtype=float)
    x.flags.writeable = False
    return x


# ------------------------------------------------------------------ guards
@pytest.mark.parametrize("args, ok", [
    ((np.zeros(3), 1.0), True),
    ((np.zeros(3), np.float64(1.0)), True),
    ((np.zeros(3), 1), False),                     # an int: numba would compile an int64 version
    ((np.zeros(3, dtype=np.int64), 1.0), False),   # the wrong dtype would be read as doubles
    ((np.zeros(3, dtype=">f8"), 1.0), False),      # byte-swapped doubles
    ((np.zeros((3, 1)), 1.0), False),              # a 2-d array
    ((np.zeros(6)[::2], 1.0), False),              # not contiguous
    ((_ro([1.0, 2.0]), 1.0), False),               # read-only where the kernel may write
    (([1.0, 2.0], 1.0), False),                    # a list (segfaults the exported function)
    ((np.zeros(3),), False),                       # too few arguments
    ((np.zeros(3), 1.0, 2.0), False),              # too many
])
def test_guard_refuses_what_the_export_would_misread(args, ok):
    guard = _aot.make_guard(["f8[1C]", "f8"])
    assert guard(*args) is ok


def test_guard_read_only_parameter_takes_both_and_checks_tuples():
    guard = _aot.make_guard(["f8[1C]r", ["i8[1C]", "b1", "i8"], "f8[2C]"])
    ok = (_ro([1.0]), (np.zeros(2, dtype=np.int64), True, 3), np.zeros((2, 2)))
    assert guard(*ok)
    assert guard(np.zeros(1), *ok[1:])  # a writeable array where read-only is declared
    assert not guard(ok[0], list(ok[1]), ok[2])  # a list for a tuple
    assert not guard(ok[0], ok[1][:2], ok[2])  # a tuple too short
    assert not guard(ok[0], (np.zeros(2), True, 3), ok[2])  # doubles for int64
    assert not guard(ok[0], (ok[1][0], 1, 3), ok[2])  # an int for a bool
    assert not guard(ok[0], ok[1], np.zeros((3, 3))[:, :2])  # a non-contiguous 2-d view


def test_guard_takes_an_array_numba_allocated():
    # numba's arrays carry a dtype equal to, but not the same object as, numpy's float64
    import numba

    @numba.njit
    def make(n):
        return np.zeros(n)

    a = make(3)
    assert _aot.make_guard(["f8[1C]"])(a)


def test_type_codes_round_trip_every_recorded_signature():
    from numba.core import types

    sigs = _aot.signatures()
    assert sigs, "the signatures file names no kernel"
    for key, entries in sigs.items():
        module, name = key.split(":")
        kernel = getattr(__import__(module, fromlist=[name]), name)
        assert isinstance(kernel, (_numba.LazyKernel,)) or hasattr(kernel, "py_func"), key
        for sig in entries:
            for code in sig["args"] + [sig["result"]]:
                t = _aot.decode_type(code)
                assert _aot.encode_type(t) == code, (key, code)
            _aot.make_guard(sig["args"])  # every argument can be guarded
    assert _aot.decode_type("f8[2C]r") == types.Array(types.float64, 2, "C", readonly=True)


def test_mode_variable_is_checked(monkeypatch):
    monkeypatch.setenv(_aot.AOT_VARIABLE, "sometimes")
    with pytest.raises(InputError, match="VIRTUAL_LAB_AOT"):
        _aot.mode()
    monkeypatch.setenv(_aot.AOT_VARIABLE, "off")
    assert _aot.mode() == "off" and _aot.prepare() is False


def _no_module(monkeypatch, tmp_path):
    """A process state without the module: an empty cache, nothing loaded, no build tried."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(_aot, "_STATE", {"module": None, "tried": False, "signatures": None, "warned": False})
    built, registered, spawned = [], [], []
    monkeypatch.setattr(_aot, "_build_in_child", lambda path: built.append(path))
    monkeypatch.setattr("atexit.register", lambda fn, *args: registered.append((fn, args)))
    monkeypatch.setattr(_aot.subprocess, "Popen", lambda argv, **kw: spawned.append((argv, kw)))
    return built, registered, spawned


def test_auto_mode_without_the_module_runs_the_jit_and_builds_at_exit(monkeypatch, tmp_path, capsys):
    """``auto``: the first run does not wait for the build (the JIT runs it); the build is a
    detached child started when the process exits, in ``wait`` mode, with its log in the cache."""
    built, registered, spawned = _no_module(monkeypatch, tmp_path)
    monkeypatch.setenv(_aot.AOT_VARIABLE, "auto")
    assert _aot.prepare() is False and _aot.prepare() is False
    assert built == [] and len(registered) == 1  # registered once per process, nothing built now
    assert "background" in capsys.readouterr().err
    fn, args = registered[0]
    fn(*args)  # what atexit does
    (argv, kw), = spawned
    assert argv[0] == sys.executable and "_aot.prepare()" in argv[-1]
    assert kw["env"][_aot.AOT_VARIABLE] == "wait" and kw["start_new_session"] is True
    assert kw["stdin"] is subprocess.DEVNULL and Path(kw["stdout"].name) == _aot.cache_root() / "build.log"
    # a module built meanwhile (another run): nothing is started
    args[0].parent.mkdir(parents=True)
    args[0].write_bytes(b"")
    fn(*args)
    assert len(spawned) == 1


def test_a_failed_build_is_not_started_again_at_every_exit(monkeypatch, tmp_path, capsys):
    """No C compiler, say: the build fails once, leaves its marker with the compiler's message, and
    the next ``auto`` runs keep to the JIT without starting it again; ``wait`` tries again, and a
    build that succeeds removes the marker."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # the real _build_in_child, a failing build command
    monkeypatch.setattr(_aot, "_STATE", {"module": None, "tried": False, "signatures": None, "warned": False})
    registered = []
    monkeypatch.setattr("atexit.register", lambda fn, *args: registered.append((fn, args)))

    class Done:
        returncode, stderr = 1, "error: command 'gcc' failed: No such file or directory\n"

    monkeypatch.setattr(_aot.subprocess, "run", lambda *a, **k: Done())
    path = _aot.module_path()
    _aot._build_in_child(path)  # what the detached child's wait-mode prepare() runs
    marker = _aot.failure_path()
    assert marker.read_text().startswith("error: command 'gcc' failed")
    capsys.readouterr()
    monkeypatch.setenv(_aot.AOT_VARIABLE, "auto")
    monkeypatch.setattr(_aot, "_STATE", {"module": None, "tried": False, "signatures": None, "warned": False})
    assert _aot.prepare() is False and registered == []  # no build registered for the exit
    err = capsys.readouterr().err
    assert "failed before" in err and "gcc" in err and "VIRTUAL_LAB_AOT=wait" in err

    def success(*a, **k):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"")
        Done.returncode = 0
        return Done()

    monkeypatch.setattr(_aot.subprocess, "run", success)
    _aot._build_in_child(path)
    assert not marker.exists()


def test_wait_mode_builds_first(monkeypatch, tmp_path):
    built, registered, spawned = _no_module(monkeypatch, tmp_path)
    monkeypatch.setenv(_aot.AOT_VARIABLE, "wait")
    assert _aot.prepare() is False  # the stand-in build made no module
    assert built == [_aot.module_path()] and registered == [] and spawned == []


def test_key_follows_the_kernels_sources(tmp_path, monkeypatch):
    k = _aot.key()
    assert k == _aot.key() and len(k) == 20
    monkeypatch.chdir(tmp_path)  # the same sources from another working directory: the same module
    assert _aot.key() == k
    monkeypatch.chdir(ROOT)
    sig = tmp_path / "sigs.json"
    data = json.loads(_aot.SIGNATURES_FILE.read_text())
    data["kernels"] = dict(list(data["kernels"].items())[:1])
    sig.write_text(json.dumps(data))
    monkeypatch.setattr(_aot, "SIGNATURES_FILE", sig)
    monkeypatch.setitem(_aot._STATE, "signatures", None)
    assert _aot.key() != k  # other signatures, another module


# ------------------------------------------------------------------ a built module
@pytest.fixture(scope="module")
def built(tmp_path_factory):
    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler: the module cannot be built here (runs use the JIT then)")
    """A module of :data:`SUBSET`, built where a process with ``NUMBA_CACHE_DIR`` = the folder
    looks for it (about 5 s: the C helpers and three small kernels)."""
    cache = tmp_path_factory.mktemp("numba-cache")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    code = ("from virtual_lab import _aot, _aot_build; "
            f"print(_aot_build.build(_aot.module_path(), kernels={list(SUBSET)!r}))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    path = Path(out.stdout.strip().splitlines()[-1])
    assert path.exists() and path.parent.parent == cache / "virtual_lab_aot"
    return cache, path


def test_exported_functions_give_the_jit_doubles(built):
    from virtual_lab.hardware import load_path, recurrence
    from virtual_lab.specimen import _libm

    _, path = built
    module = _aot._load(path)
    rng = np.random.default_rng(11)
    for _ in range(20):
        x = rng.normal(size=int(rng.integers(1, 40))) * 10.0 ** rng.integers(-8, 8)
        assert getattr(module, _aot.export_name(SUBSET[0], 0))(x) == recurrence.abs_max(x)
        out_a, out_j = np.empty_like(x), np.empty_like(x)
        getattr(module, _aot.export_name(SUBSET[1], 0))(x, out_a)
        _libm._cbrt(x, out_j)
        assert out_a.tobytes() == out_j.tobytes()
        knots = np.cumsum(rng.uniform(0.1, 1.0, size=int(rng.integers(2, 12))))
        f = rng.normal(size=knots.size)
        c_a, ok_a = getattr(module, _aot.export_name(SUBSET[2], 0))(knots, f)
        c_j, ok_j = load_path._natural_spline(knots, f)
        assert ok_a == ok_j and c_a.tobytes() == c_j.tobytes()


def test_a_process_with_the_module_runs_without_numba(built):
    cache, _ = built
    script = textwrap.dedent("""
        import sys, numpy as np
        from virtual_lab.hardware import recurrence
        from virtual_lab.specimen import _libm
        x = np.linspace(-3.0, 2.0, 7)
        a = recurrence.abs_max(x)
        out = np.empty_like(x); _libm._cbrt(x, out)
        print("numba" in sys.modules, a, out.tobytes().hex())
        b = recurrence.abs_max(np.arange(-3, 3))   # int64: refused by the guard, the JIT runs it
        print("numba" in sys.modules, b)
    """)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT), VIRTUAL_LAB_AOT="auto")
    lines = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                           check=True).stdout.split("\n")
    first, second = lines[0].split(), lines[1].split()
    from virtual_lab.hardware import recurrence
    from virtual_lab.specimen import _libm

    x = np.linspace(-3.0, 2.0, 7)
    out = np.empty_like(x)
    _libm._cbrt(x, out)
    assert first == ["False", repr(recurrence.abs_max(x)), out.tobytes().hex()]
    assert second == ["True", repr(recurrence.abs_max(np.arange(-3, 3)))]


def test_a_stale_or_missing_module_is_not_loaded(tmp_path):
    # a module under another key (another source version) is never found: the key is a folder
    script = "from virtual_lab import _aot; print(_aot.loaded())"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), PYTHONPATH=str(ROOT), VIRTUAL_LAB_AOT="auto")
    (tmp_path / "virtual_lab_aot" / "0123456789abcdef0123").mkdir(parents=True)
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "None"


def test_without_the_signatures_file_a_run_uses_the_jit(tmp_path):
    # a broken install (no _aot_kernels.json): prepare() says so once and returns False; no call fails
    script = textwrap.dedent(f"""
        from pathlib import Path
        from virtual_lab import _aot, _numba
        _aot.SIGNATURES_FILE = Path({str(tmp_path / 'missing.json')!r})
        print(_numba.use_ahead_of_time(), _aot.loaded())
        import numpy as np
        from virtual_lab.hardware import recurrence
        print(recurrence.abs_max(np.array([-2.0, 1.0])))
    """)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), PYTHONPATH=str(ROOT), VIRTUAL_LAB_AOT="auto")
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["False", "None", "2.0"]
    assert done.stderr.count("no ahead-of-time kernels") == 1
